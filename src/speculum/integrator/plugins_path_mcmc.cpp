// Markov chain integrators over path space: mlt (Veach & Guibas 1997; MEMLT with
// manifoldPerturbation), erpt (Cline et al. 2005) and mept (erpt with the manifold perturbation,
// Jakob & Marschner 2012).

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
        // MEPT, the configuration of [Jakob12]: erpt with the manifold perturbation only.
        {"mept",
         [](const Properties &p, const PluginContext &) -> ObjectPtr {
             return std::make_shared<ERPTIntegrator>(ERPTSettings::from_properties(p, true));
         },
         true},
    };
}

} // namespace speculum
