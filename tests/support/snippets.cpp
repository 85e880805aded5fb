#include "support/snippets.h"

#include "speculum/core/error.h"
#include "speculum/scene/loader.h"

#include <gtest/gtest.h>

namespace speculum::test {

std::shared_ptr<BSDF> load_bsdf(const std::string &bsdf_xml) {
    const std::string xml = R"(<scene version="0.6.0"><sensor type="perspective"/>
<shape type="sphere">)" + bsdf_xml +
                            "</shape></scene>";
    auto scene = load_scene_string(xml, "snippet.xml");
    return scene->shapes().at(0)->bsdf_ptr();
}

void expect_load_error(const std::string &bsdf_xml, std::initializer_list<std::string> parts) {
    try {
        load_bsdf(bsdf_xml);
        ADD_FAILURE() << "expected a SceneError for " << bsdf_xml;
    } catch (const SceneError &e) {
        for (auto &p : parts)
            EXPECT_NE(std::string(e.what()).find(p), std::string::npos)
                << "message '" << e.what() << "' lacks '" << p << "'";
    }
}

std::string scene_error_of(const std::function<void()> &f) {
    try {
        f();
    } catch (const SceneError &e) {
        return e.what();
    }
    return "(no error)";
}

} // namespace speculum::test
