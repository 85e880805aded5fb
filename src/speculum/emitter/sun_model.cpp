#include "speculum/emitter/sun_model.h"

#include <algorithm>
#include <cmath>
#include <span>

namespace speculum {

namespace {

// --- Data tables -------------------------------------------------------------------------------
// Provenance: the four spectra below are the tables of M. Iqbal, "An Introduction to Solar
// Radiation" (Academic Press, 1983), as reproduced by Preetham, Shirley and Smits, "A Practical
// Analytic Model for Daylight" (SIGGRAPH 1999), Appendix A.2 and its sample code, and as Mitsuba
// 0.6 ships them in src/emitters/sunsky/sunmodel.h (the values are copied from there, with the
// same irregular wavelength grid of the ozone table). They are physical data.

// Ozone absorption coefficient k_o in cm^-1 [Iqbal, p. 127].
constexpr double ko_wavelengths[] = {
    300, 305, 310, 315, 320, 325, 330, 335, 340, 345, 350, 355, 445, 450, 455, 460,
    465, 470, 475, 480, 485, 490, 495, 500, 505, 510, 515, 520, 525, 530, 535, 540,
    545, 550, 555, 560, 565, 570, 575, 580, 585, 590, 595, 600, 605, 610, 620, 630,
    640, 650, 660, 670, 680, 690, 700, 710, 720, 730, 740, 750, 760, 770, 780, 790};
constexpr double ko_values[] = {
    10.0, 4.8,  2.7,  1.35, .8,   .380, .160, .075, .04,  .019, .007, .0,   .003, .003, .004, .006,
    .008, .009, .012, .014, .017, .021, .025, .03,  .035, .04,  .045, .048, .057, .063, .07,  .075,
    .08,  .085, .095, .103, .110, .12,  .122, .12,  .118, .115, .12,  .125, .130, .12,  .105, .09,
    .079, .067, .057, .048, .036, .028, .023, .018, .014, .011, .010, .009, .007, .004, .0,   .0};

// Mixed-gas absorption coefficient k_g in cm^-1 [Iqbal, p. 130].
constexpr double kg_wavelengths[] = {759, 760, 770, 771};
constexpr double kg_values[] = {0, 3.0, 0.210, 0};

// Water-vapour absorption coefficient k_wa in cm^-1 [Iqbal, p. 130].
constexpr double kwa_wavelengths[] = {689, 690, 700, 710, 720, 730, 740,
                                      750, 760, 770, 780, 790, 800};
constexpr double kwa_values[] = {0,        0.160e-1, 0.240e-1, 0.125e-1, 0.100e+1,
                                 0.870,    0.610e-1, 0.100e-2, 0.100e-4, 0.100e-4,
                                 0.600e-3, 0.175e-1, 0.360e-1};

// Extraterrestrial solar spectral radiance in W m^-2 sr^-1 nm^-1, 380..750 nm in 10 nm steps.
constexpr double sol_wavelengths[] = {
    380, 390, 400, 410, 420, 430, 440, 450, 460, 470, 480, 490, 500, 510, 520, 530, 540, 550, 560,
    570, 580, 590, 600, 610, 620, 630, 640, 650, 660, 670, 680, 690, 700, 710, 720, 730, 740, 750};
constexpr double sol_values[] = {
    16559.0, 16233.7, 21127.5, 25888.2, 25829.1, 24232.3, 26760.5, 29658.3, 30545.4, 30057.5,
    30663.7, 28830.4, 28712.1, 27825.0, 27100.6, 27233.6, 26361.3, 25503.8, 25060.2, 25311.6,
    25355.9, 25134.2, 24631.5, 24173.2, 23685.3, 23212.1, 22827.7, 22339.8, 21970.2, 21526.7,
    21097.9, 20728.3, 20240.4, 19870.8, 19427.2, 19072.4, 18628.9, 18259.2};

// CIE 1931 2-degree standard observer, 380..780 nm in 5 nm steps (the CIE's own tabulation,
// e.g. CIE 15:2004 Table T.4 / CVRL ciexyz31). Mitsuba integrates against the 1 nm table over
// 360..830 nm; the 5 nm table linearly interpolated differs from it by far less than 0.1 % for
// the smooth solar spectrum, which vanishes outside 375..755 nm.
constexpr double cie_start = 380, cie_step = 5;
constexpr double cie_x[] = {
    0.001368, 0.002236, 0.004243, 0.007650, 0.014310, 0.023190, 0.043510, 0.077630, 0.134380,
    0.214770, 0.283900, 0.328500, 0.348280, 0.348060, 0.336200, 0.318700, 0.290800, 0.251100,
    0.195360, 0.142100, 0.095640, 0.057950, 0.032010, 0.014700, 0.004900, 0.002400, 0.009300,
    0.029100, 0.063270, 0.109600, 0.165500, 0.225750, 0.290400, 0.359700, 0.433450, 0.512050,
    0.594500, 0.678400, 0.762100, 0.842500, 0.916300, 0.978600, 1.026300, 1.056700, 1.062200,
    1.045600, 1.002600, 0.938400, 0.854450, 0.751400, 0.642400, 0.541900, 0.447900, 0.360800,
    0.283500, 0.218700, 0.164900, 0.121200, 0.087400, 0.063600, 0.046770, 0.032900, 0.022700,
    0.015840, 0.011359, 0.008111, 0.005790, 0.004109, 0.002899, 0.002049, 0.001440, 0.001000,
    0.000690, 0.000476, 0.000332, 0.000235, 0.000166, 0.000117, 0.000083, 0.000059, 0.000042};
constexpr double cie_y[] = {
    0.000039, 0.000064, 0.000120, 0.000217, 0.000396, 0.000640, 0.001210, 0.002180, 0.004000,
    0.007300, 0.011600, 0.016840, 0.023000, 0.029800, 0.038000, 0.048000, 0.060000, 0.073900,
    0.090980, 0.112600, 0.139020, 0.169300, 0.208020, 0.258600, 0.323000, 0.407300, 0.503000,
    0.608200, 0.710000, 0.793200, 0.862000, 0.914850, 0.954000, 0.980300, 0.994950, 1.000000,
    0.995000, 0.978600, 0.952000, 0.915400, 0.870000, 0.816300, 0.757000, 0.694900, 0.631000,
    0.566800, 0.503000, 0.441200, 0.381000, 0.321000, 0.265000, 0.217000, 0.175000, 0.138200,
    0.107000, 0.081600, 0.061000, 0.044580, 0.032000, 0.023200, 0.017000, 0.011920, 0.008210,
    0.005723, 0.004102, 0.002929, 0.002091, 0.001484, 0.001047, 0.000740, 0.000520, 0.000361,
    0.000249, 0.000172, 0.000120, 0.000085, 0.000060, 0.000042, 0.000030, 0.000021, 0.000015};
constexpr double cie_z[] = {
    0.006450, 0.010550, 0.020050, 0.036210, 0.067850, 0.110200, 0.207400, 0.371300, 0.645600,
    1.039050, 1.385600, 1.622960, 1.747060, 1.782600, 1.772110, 1.744100, 1.669200, 1.528100,
    1.287640, 1.041900, 0.812950, 0.616200, 0.465180, 0.353300, 0.272000, 0.212300, 0.158200,
    0.111700, 0.078250, 0.057250, 0.042160, 0.029840, 0.020300, 0.013400, 0.008750, 0.005750,
    0.003900, 0.002750, 0.002100, 0.001800, 0.001650, 0.001400, 0.001100, 0.001000, 0.000800,
    0.000600, 0.000340, 0.000240, 0.000190, 0.000100, 0.000050, 0.000030, 0.000020, 0.000010,
    0.000000, 0.000000, 0.000000, 0.000000, 0.000000, 0.000000, 0.000000, 0.000000, 0.000000,
    0.000000, 0.000000, 0.000000, 0.000000, 0.000000, 0.000000, 0.000000, 0.000000, 0.000000,
    0.000000, 0.000000, 0.000000, 0.000000, 0.000000, 0.000000, 0.000000, 0.000000, 0.000000};
constexpr int cie_count = int(std::size(cie_y));
static_assert(std::size(cie_x) == 81 && std::size(cie_y) == 81 && std::size(cie_z) == 81);
static_assert(std::size(ko_wavelengths) == std::size(ko_values));
static_assert(std::size(kwa_wavelengths) == std::size(kwa_values));
static_assert(std::size(sol_wavelengths) == std::size(sol_values));

/// A piecewise-linear spectrum through (wavelength, value) knots, zero outside the knots
/// (Mitsuba's InterpolatedSpectrum::eval).
double interpolate(std::span<const double> wl, std::span<const double> v, double lambda) {
    if (lambda < wl.front() || lambda > wl.back()) return 0;
    const size_t i = size_t(std::upper_bound(wl.begin(), wl.end(), lambda) - wl.begin());
    if (i >= wl.size()) return v.back();
    const double t = (lambda - wl[i - 1]) / (wl[i] - wl[i - 1]);
    return v[i - 1] * (1 - t) + v[i] * t;
}

double cie_at(const double *table, double lambda) {
    const double x = (lambda - cie_start) / cie_step;
    if (x < 0 || x > cie_count - 1) return 0;
    const int i = std::min(int(x), cie_count - 2);
    const double t = x - i;
    return table[i] * (1 - t) + table[i + 1] * t;
}

} // namespace

Vec3 spherical_to_direction(const SphericalCoordinates &c) {
    const Float st = std::sin(c.theta);
    return Vec3(std::sin(c.phi) * st, std::cos(c.theta), -std::cos(c.phi) * st);
}

SphericalCoordinates direction_to_spherical(const Vec3 &d) {
    Float phi = std::atan2(d.x, -d.z);
    if (phi < 0) phi += 2 * Pi;
    return {std::acos(std::clamp(d.y, Float(-1), Float(1))), phi};
}

SphericalCoordinates sun_coordinates(const DateTime &date, const Location &where) {
    // --- Days since JD 2451545.0 (noon UT, 1 January 2000) [Blanco-Muriel01, Sec. 3.1] ------
    const double dec_hours = date.hour - where.timezone + (date.minute + date.second / 60.0) / 60.0;
    const int aux1 = (date.month - 14) / 12; // integer arithmetic as in the PSA reference code
    const int aux2 = (1461 * (date.year + 4800 + aux1)) / 4 +
                     (367 * (date.month - 2 - 12 * aux1)) / 12 -
                     (3 * ((date.year + 4900 + aux1) / 100)) / 4 + date.day - 32075;
    const double julian_date = double(aux2) - 0.5 + dec_hours / 24.0;
    const double n = julian_date - 2451545.0;

    // --- Ecliptic longitude and obliquity (radians) [Blanco-Muriel01, Eq. 4-8] ---------------
    const double omega = 2.1429 - 0.0010394594 * n;
    const double mean_longitude = 4.8950630 + 0.017202791698 * n;
    const double anomaly = 6.2400600 + 0.0172019699 * n;
    const double ecl_longitude = mean_longitude + 0.03341607 * std::sin(anomaly) +
                                 0.00034894 * std::sin(2 * anomaly) - 0.0001134 -
                                 0.0000203 * std::sin(omega);
    const double ecl_obliquity = 0.4090928 - 6.2140e-9 * n + 0.0000396 * std::cos(omega);

    // --- Right ascension and declination [Blanco-Muriel01, Eq. 9-10] ---------------------------
    const double sin_lon = std::sin(ecl_longitude);
    double right_ascension = std::atan2(std::cos(ecl_obliquity) * sin_lon, std::cos(ecl_longitude));
    if (right_ascension < 0) right_ascension += 2 * Pi;
    const double declination = std::asin(std::sin(ecl_obliquity) * sin_lon);

    // --- Local zenith angle and azimuth [Blanco-Muriel01, Eq. 11-17] ---------------------------
    const double gmst = 6.6974243242 + 0.0657098283 * n + dec_hours;
    const double lmst = deg_to_rad(gmst * 15 + where.longitude);
    const double lat = deg_to_rad(where.latitude);
    const double hour_angle = lmst - right_ascension;
    double zenith = std::acos(std::cos(lat) * std::cos(hour_angle) * std::cos(declination) +
                              std::sin(declination) * std::sin(lat));
    double azimuth = std::atan2(-std::sin(hour_angle), std::tan(declination) * std::cos(lat) -
                                                           std::sin(lat) * std::cos(hour_angle));
    if (azimuth < 0) azimuth += 2 * Pi;
    // Parallax: earth mean radius / astronomical unit (km / km).
    zenith += (6371.01 / 149597890.0) * std::sin(zenith);
    return {zenith, azimuth};
}

Float sun_angular_radius() {
    return deg_to_rad(0.5358 * 0.5);
}

Spectrum sun_radiance(Float theta, Float turbidity) {
    // --- Attenuated spectrum on 350..800 nm, 5 nm steps [Preetham99, Appendix A.2] -------------
    const double beta = 0.04608365822050 * turbidity - 0.04586025928522; // Angstrom turbidity
    // Relative optical mass (Kasten's formula, theta in degrees inside the power).
    const double m = 1.0 / (std::cos(theta) + 0.15 * std::pow(93.885 - theta / Pi * 180.0, -1.253));
    constexpr int count = 91;
    double data[count];
    for (int i = 0; i < count; ++i) {
        const double lambda = 350 + 5 * i, um = lambda / 1000;
        const double tau_r = std::exp(-m * 0.008735 * std::pow(um, -4.08)); // Rayleigh
        const double alpha = 1.3;                                           // aerosol size ratio
        const double tau_a = std::exp(-m * beta * std::pow(um, -alpha));
        const double l_ozone = 0.35; // cm (NTP)
        const double tau_o =
            std::exp(-m * interpolate(ko_wavelengths, ko_values, lambda) * l_ozone);
        const double kg = interpolate(kg_wavelengths, kg_values, lambda);
        const double tau_g = std::exp(-1.41 * kg * m / std::pow(1 + 118.93 * kg * m, 0.45));
        const double w = 2.0; // precipitable water vapour, cm
        const double kwa = interpolate(kwa_wavelengths, kwa_values, lambda);
        const double tau_wa =
            std::exp(-0.2385 * kwa * w * m / std::pow(1 + 20.07 * kwa * w * m, 0.45));
        data[i] = interpolate(sol_wavelengths, sol_values, lambda) * tau_r * tau_a * tau_o * tau_g *
                  tau_wa;
    }

    // --- XYZ against the CIE observer, normalised by the integral of y-bar, then sRGB ---------
    // Both integrands are piecewise linear; a 0.25 nm midpoint rule is exact to ~1e-6.
    double X = 0, Y = 0, Z = 0, Ynorm = 0;
    const double h = 0.25;
    for (double lambda = cie_start + h / 2; lambda < cie_start + cie_step * (cie_count - 1);
         lambda += h) {
        double s = 0;
        if (lambda >= 350 && lambda <= 800) {
            const double x = (lambda - 350) / 5;
            const int i = std::min(int(x), count - 2);
            const double t = x - i;
            s = data[i] * (1 - t) + data[i + 1] * t;
        }
        const double yb = cie_at(cie_y, lambda);
        X += s * cie_at(cie_x, lambda);
        Y += s * yb;
        Z += s * cie_at(cie_z, lambda);
        Ynorm += yb;
    }
    X /= Ynorm;
    Y /= Ynorm;
    Z /= Ynorm;
    // XYZ -> linear Rec. 709 (the matrix of Mitsuba's Spectrum::fromXYZ).
    Spectrum rgb(3.240479 * X - 1.537150 * Y - 0.498535 * Z,
                 -0.969256 * X + 1.875991 * Y + 0.041556 * Z,
                 0.055648 * X - 0.204043 * Y + 1.057311 * Z);
    return Spectrum(std::max(0.0, rgb.r), std::max(0.0, rgb.g), std::max(0.0, rgb.b));
}

Vec2 sample02(uint32_t i) {
    // Van der Corput (bit reversal) and Sobol' dimension 2 [Kollig02].
    uint32_t a = i;
    a = (a << 16) | (a >> 16);
    a = ((a & 0x00ff00ffu) << 8) | ((a & 0xff00ff00u) >> 8);
    a = ((a & 0x0f0f0f0fu) << 4) | ((a & 0xf0f0f0f0u) >> 4);
    a = ((a & 0x33333333u) << 2) | ((a & 0xccccccccu) >> 2);
    a = ((a & 0x55555555u) << 1) | ((a & 0xaaaaaaaau) >> 1);
    uint32_t b = 0;
    for (uint32_t v = 1u << 31; i != 0; i >>= 1, v ^= v >> 1)
        if (i & 1) b ^= v;
    return Vec2(a * 0x1p-32, b * 0x1p-32);
}

} // namespace speculum
