// Markov chain integrators in primary sample space: pssmlt (Kelemen et al. 2002; multiplexed,
// Hachisuka et al. 2014).

#include "speculum/integrator/pssmlt/pssmlt.h"
#include "speculum/scene/plugins.h"

namespace speculum {

std::vector<PluginEntry> pssmlt_plugins() {
    return {
        {"pssmlt",
         [](const Properties &p, const PluginContext &) -> ObjectPtr {
             return std::make_shared<PSSMLTIntegrator>(PSSMLTSettings::from_properties(p));
         }},
    };
}

} // namespace speculum
