#pragma once
// The LIGGGHTS input deck of a repose run, written from the same config the embedded engine reads
// (engine/experiments/repose_config.hpp), so "engine": "liggghts" runs the same test: the same
// materials and pair laws (Hertz-Mindlin with tangential history and EPSD/EPSD2 rolling), the same
// tube, plate, particle count, insertion region, time step, gravity and stage rules (fill until
// settled, strike off at fill height, lift until the rim clears the heap, rest until settled).
// Engine-internal (engine/liggghts/ only).
//
// What LIGGGHTS cannot express is refused, naming the field, never mapped to something else:
//  - pairs.<a>-<b>.surface_energy_J_m2 > 0: our JKR law (LIGGGHTS-PUBLIC has SJKR, a different
//    cohesion law with another parameter, and no JKR);
//  - pairs.<a>-<b>.dynamic_friction != sliding_friction (LIGGGHTS has one Coulomb coefficient);
//  - pairs.<a>-<b>.rolling_damping_ratio > 0 with rolling_model "epsd2" (LIGGGHTS' epsd2 has no
//    viscous rolling damping; "epsd" has it, as coefficientRollingViscousDamping);
//  - particles.size_distribution.kind other than "monodisperse" (the deck inserts one size).
// Each wall (tube, plate) gets its own rolling model, as each pair has its own here; the particle
// pairs share LIGGGHTS' one pair style, which a repose run (one particle material) needs anyway.
// Known differences that stay (docs/scale_out.md): the tube is a 72-facet STL mesh tangent to the
// inner radius (ours is an exact cylinder); the plate is LIGGGHTS' infinite plane, and particles
// beyond plate.radius_m are removed at the end (ours drops them as they fall off its edge); the
// random insertion uses LIGGGHTS' own generator, seeded from the config's seed.
#include <cstdint>
#include <string>

#include "engine/experiments/repose_config.hpp"

namespace regocal {

// Throws ConfigError naming the first field of the run that LIGGGHTS cannot express (list above).
void require_liggghts_can_express(const ReposeConfig& c);

// LIGGGHTS wants primes above 10,000 as random seeds: the first prime at or above
// 10007 + 1009 x seed, so every config seed has its own insertion.
std::int64_t liggghts_seed(std::uint64_t seed);

struct LiggghtsDeck {
  std::string input;        // the deck (in.repose)
  std::string tube_stl;     // ASCII STL of the open tube, base at z = 0
  std::int64_t seed = 0;    // insertion seed used
  double max_lift_m = 0;    // the rim's highest possible height (the domain reaches above it)
};

// The deck of one repose run. It reads `tube_file` and writes `dump_file` (id x y z radius vx vy vz
// of the final heap) in its working directory, and prints "REGOCAL ..." lines that
// parse_liggghts_log (liggghts_repose.hpp) turns into the stage measures.
LiggghtsDeck write_liggghts_repose_deck(const ReposeConfig& c, const std::string& tube_file, const std::string& dump_file);

// ASCII STL of an open cylinder shell, `facets` flat facets around whose mid-lines touch the
// radius (vertices at radius / cos(pi / facets)), `rings` bands up the height, normals inward.
std::string cylinder_shell_stl(double radius_m, double height_m, int facets, int rings);

}  // namespace regocal
