#pragma once
// Scene-file snippets for plugin tests: a BSDF (or its error) instantiated through the real
// loader, inside a minimal scene written to the virtual file "snippet.xml".

#include "speculum/bsdf/bsdf.h"

#include <functional>
#include <initializer_list>
#include <memory>
#include <string>

namespace speculum::test {

/// Loads `<scene><sensor/><shape type="sphere">BSDF_XML</shape></scene>` and returns the
/// sphere's BSDF.
std::shared_ptr<BSDF> load_bsdf(const std::string &bsdf_xml);

/// Expects loading `bsdf_xml` (as load_bsdf) to throw a SceneError whose message contains
/// every string in `parts`; records a GoogleTest failure otherwise.
void expect_load_error(const std::string &bsdf_xml, std::initializer_list<std::string> parts);

/// The message of the SceneError that `f` throws, or "(no error)".
std::string scene_error_of(const std::function<void()> &f);

} // namespace speculum::test
