// Markov chain integrators over path space: mlt (Veach & Guibas 1997) and erpt (Cline et al. 2005).

#include "speculum/integrator/erpt/erpt.h"
#include "speculum/integrator/mlt/mlt.h"
#include "speculum/scene/plugins.h"

namespace speculum {

std::vector<PluginEntry> path_mcmc_plugins() {
    return {
        {"mlt",
         [](const Properties &p, const PluginContext &) -> ObjectPtr {
             return std::make_shared<MLTIntegrator>(MLTSettings::from_properties(p));
         },
         true},
        {"erpt",
         [](const Properties &p, const PluginContext &) -> ObjectPtr {
             return std::make_shared<ERPTIntegrator>(ERPTSettings::from_properties(p));
         },
         true},
    };
}

} // namespace speculum
