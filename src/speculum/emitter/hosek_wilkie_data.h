#pragma once
// The coefficient tables of the Hosek-Wilkie sky model, RGB version 1.4a ([Hosek12]; data and
// licence in hosek_wilkie_data.cpp). Index [channel][offset]:
//   rgb_params:   offset = ((albedo * 10 + (turbidity - 1)) * 6 + control_point) * 9 + parameter
//   rgb_radiance: offset =  (albedo * 10 + (turbidity - 1)) * 6 + control_point
// with albedo in {0, 1}, turbidity in 1..10, control_point 0..5 of the quintic Bezier curve over
// (solar elevation / (pi / 2))^(1/3), parameter 0..8 = A, B, C, D, E, F, G, I, H of
// [Hosek12, Eq. 9] (that order: index 7 weighs sqrt(cos theta), index 8 is the aureole H).

namespace speculum::hosek_wilkie {

extern const double rgb_params[3][1080];
extern const double rgb_radiance[3][120];

} // namespace speculum::hosek_wilkie
