#pragma once
// Complex indices of refraction of the conductors Mitsuba 0.6 names with the `material`
// parameter of `conductor` and `roughconductor`, reduced to linear RGB as Mitsuba's RGB build
// does (see conductor_data.cpp for the provenance of the numbers).

#include "speculum/core/spectrum.h"

#include <optional>
#include <string>
#include <vector>

namespace speculum {

/// eta + i k of a conductor relative to vacuum, per RGB channel.
struct ConductorIOR {
    Spectrum eta, k;
};

/// The named conductor (exact, case-sensitive name as Mitsuba's data/ior/<name>.eta.spd; "none"
/// in any case is the perfect mirror eta = 0, k = 1). nullopt for an unknown name.
std::optional<ConductorIOR> lookup_conductor(const std::string &name);

/// Every accepted name, "none" first, in table order.
const std::vector<std::string> &conductor_names();

} // namespace speculum
