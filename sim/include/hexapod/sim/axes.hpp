#pragma once
// The DMC-4080's axes as this model numbers them: A-F drive legs 1-6, G and H exist
// without a leg, M and N are virtual axes (no motor, no encoder) usable as an ECAM master.
#include <cstdint>
#include <optional>

#include "hexapod/sim/plant.hpp"

namespace hexapod::sim {

inline constexpr int kControllerAxes = 10;  // A-H, M, N
inline constexpr int kRealAxes = 8;         // A-H
inline constexpr int kAxisA = 0, kAxisB = 1, kAxisC = 2, kAxisD = 3, kAxisE = 4, kAxisF = 5,
                     kAxisG = 6, kAxisH = 7, kAxisM = 8, kAxisN = 9;

// Axis index <-> letter: 0..7 = 'A'..'H', 8 = 'M', 9 = 'N'.
char axis_letter(int axis);
std::optional<int> axis_from_letter(char letter);
inline constexpr bool is_virtual_axis(int axis) { return axis == kAxisM || axis == kAxisN; }
// Axes A-F drive legs 1-6: leg index (0-5) of an axis, if it drives one.
inline constexpr std::optional<int> leg_of_axis(int axis) {
  return axis >= 0 && axis < kLegs ? std::optional<int>(axis) : std::nullopt;
}

// A set of axes, one bit per axis index.
using AxisMask = std::uint16_t;
inline constexpr AxisMask axis_bit(int axis) { return static_cast<AxisMask>(1u << axis); }
inline constexpr AxisMask kLegAxes = 0x003F;      // A-F
inline constexpr AxisMask kRealAxesMask = 0x00FF; // A-H
inline constexpr AxisMask kAllAxes = 0x03FF;      // A-H, M, N
inline constexpr bool has_axis(AxisMask mask, int axis) { return (mask & axis_bit(axis)) != 0; }

}  // namespace hexapod::sim
