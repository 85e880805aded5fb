#pragma once
// The plugin tables: one explicit list of {Mitsuba name, factory} per object kind (STYLE.md:
// no static self-registration). Factories read their parameters from the property bag and
// resolve file names through the context.

#include "speculum/core/properties.h"
#include "speculum/scene/file_resolver.h"

#include <filesystem>
#include <functional>
#include <set>
#include <string>
#include <vector>

namespace speculum {

struct PluginContext {
    const FileResolver *resolver = nullptr;
    /// Folder of the file the plugin was written in.
    std::filesystem::path directory;
    bool strict = false;

    /// Resolves the string parameter `name` to an existing file; throws SceneError at the
    /// parameter's location if it does not exist.
    std::filesystem::path resolve_file(const Properties &props, const std::string &name) const;
};

using PluginFactory = std::function<ObjectPtr(const Properties &, const PluginContext &)>;

struct PluginEntry {
    const char *name;
    PluginFactory create;
    /// False while the plugin does not read every Mitsuba parameter yet: unread parameters are
    /// then warnings instead of errors.
    bool complete = true;
};

// Families of plugins, each list defined beside its models (one explicit list per file, joined
// into the per-kind tables by plugins.cpp).
std::vector<PluginEntry> microfacet_bsdf_plugins(); // bsdf/plugins_microfacet.cpp
std::vector<PluginEntry> layered_bsdf_plugins();    // bsdf/plugins_layered.cpp
std::vector<PluginEntry> misc_bsdf_plugins();       // bsdf/plugins_misc.cpp
std::vector<PluginEntry> texture_plugins();         // texture/plugins_texture.cpp
std::vector<PluginEntry> emitter_plugins();         // emitter/plugins_emitter.cpp
std::vector<PluginEntry> sunsky_plugins();          // emitter/plugins_sunsky.cpp
std::vector<PluginEntry> pssmlt_plugins();          // integrator/pssmlt/plugins_pssmlt.cpp
std::vector<PluginEntry> path_mcmc_plugins();       // integrator/plugins_path_mcmc.cpp (mlt, erpt)
std::vector<PluginEntry> medium_plugins();          // medium/plugins_medium.cpp
std::vector<PluginEntry> phase_plugins();           // medium/plugins_medium.cpp
std::vector<PluginEntry> volume_plugins();          // medium/plugins_medium.cpp

/// The table of implemented plugins of a kind.
const std::vector<PluginEntry> &plugin_table(ObjectKind kind);

/// Mitsuba's default objects when a scene leaves them out.
ObjectPtr make_default_bsdf();
ObjectPtr make_default_film();
ObjectPtr make_default_sampler();
ObjectPtr make_default_rfilter();
ObjectPtr make_default_integrator();

/// A stand-in for a plugin this build does not implement (kept so references resolve).
class UnsupportedObject final : public Object {
public:
    UnsupportedObject(ObjectKind kind, std::string type) : m_kind(kind), m_type(std::move(type)) {}
    ObjectKind kind() const override { return m_kind; }
    const std::string &type() const { return m_type; }
    std::string to_string() const override { return "unsupported " + m_type; }

private:
    ObjectKind m_kind;
    std::string m_type;
};

} // namespace speculum
