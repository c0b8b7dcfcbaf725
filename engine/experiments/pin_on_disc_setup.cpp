// The pin-on-disc cell (docs/pin_on_disc.md, "Model"): simulant inserted loosely over pin + feed
// zone, the disc (plane 0, its surface slides), frictionless side and feed-end walls, a temporary
// trailing-end wall for the settle stage, and the load-controlled pin mesh held above the layer.
#include <algorithm>
#include <cmath>

#include "engine/experiments/pin_on_disc_mesh.hpp"
#include "engine/experiments/pin_on_disc_parts.hpp"
#include "engine/particles/insertion.hpp"

namespace regocal::pin_on_disc {

namespace {
// The pin starts this far above the loose fill (in reference diameters): clear of every grain.
constexpr double kPinStartClearanceDiameters = 0.1;
// The loose random insertion jams near a solid fraction of 0.3, so the simulant goes into a region
// this many times the layer thickness and settles to the layer.
constexpr double kLooseFillHeightFactor = 2.2;
}  // namespace

double PinCell::pin_bottom_z(const System& sys) const { return pin_bottom_start_m + sys.mesh(pin_mesh).mesh.offset_m.z; }

long layer_particle_count(const PinOnDiscConfig& c) {
  // Enough for the target layer thickness over pin + feed zone at the packing fraction.
  const SizeDistribution& sizes = c.setup.particles.sizes;
  const double d_ref = 2 * std::cbrt(sizes.mean_cubed_radius_m3());
  const double L = c.length_m, W = c.slice_width_diameters * d_ref;
  const double feed = c.feed_length_diameters * d_ref, h_layer = c.layer_thickness_diameters * d_ref;
  const double v_mean = 4.0 / 3.0 * M_PI * sizes.mean_cubed_radius_m3();
  return std::max<long>(1, std::lround(c.packing_fraction * h_layer * (L + feed) * W / v_mean));
}

PinCell build_cell(System& sys, const PinOnDiscConfig& c) {
  const SizeDistribution& sizes = c.setup.particles.sizes;
  PinCell cell;
  const double r_ref = std::cbrt(sizes.mean_cubed_radius_m3());
  const double d_ref = 2 * r_ref, r_max = sizes.max_radius_m();
  cell.d_ref_m = d_ref;
  cell.r_max_m = r_max;
  cell.r_min_m = sizes.min_radius_m();
  const double L = c.length_m, W = c.slice_width_diameters * d_ref;
  const double feed = c.feed_length_diameters * d_ref, h_layer = c.layer_thickness_diameters * d_ref;
  cell.slice_width_m = W;
  cell.feed_length_m = feed;
  cell.face_area_m2 = L * W;
  cell.full_area_m2 = L * c.full_width_m;
  if (W > c.full_width_m) throw ConfigError("pin.slice_width_diameters", "the slice is wider than pin.full_width_m");
  if (W < 2.5 * r_max) throw ConfigError("pin.slice_width_diameters", "the slice must be wider than 1.25 of the largest particle diameter");

  const long count = layer_particle_count(c);
  const double fill_top = kLooseFillHeightFactor * h_layer + 2 * r_max;
  insert_particles(sys.particles(), InsertionRegion::box({-feed, 0, 0}, {L, W, fill_top}), count, sizes,
                   c.setup.particles.material, c.setup.particles.density_kg_m3, c.setup.seed, "cell.layer_thickness_diameters");

  // Walls. Plane 0 is the disc.
  auto plane = [&](const char* name, int material, Vec3 point, Vec3 normal, bool measure) {
    PlaneWall w;
    w.name = name;
    w.material = material;
    w.point_m = point;
    w.normal = normal;
    w.measure_force = measure;
    return sys.add_plane(w);
  };
  cell.disc_plane = plane("disc", c.disc_material, {0, 0, 0}, {0, 0, 1}, true);
  plane("side_y_min", c.side_wall_material, {0, 0, 0}, {0, 1, 0}, false);
  plane("side_y_max", c.side_wall_material, {0, W, 0}, {0, -1, 0}, false);
  plane("feed_end", c.side_wall_material, {-feed, 0, 0}, {1, 0, 0}, false);
  // While the layer settles under the load nothing feeds it, so a weak layer would be squeezed out
  // at the open trailing end: a frictionless wall holds it there and is moved away when the disc starts.
  cell.trailing_plane = plane("settle_trailing_end", c.side_wall_material, {L, 0, 0}, {-1, 0, 0}, false);

  const double tri = c.triangle_size_diameters * d_ref;
  cell.nx = std::max(1, static_cast<int>(std::lround(L / tri)));
  cell.ny = std::max(1, static_cast<int>(std::lround(W / tri)));
  const double front_h = std::min(c.height_m, c.front_height_diameters * d_ref);
  cell.front_height_m = front_h;
  const int nz = std::max(1, static_cast<int>(std::lround(front_h / tri)));
  const double pin_z0 = fill_top + kPinStartClearanceDiameters * d_ref;
  cell.pin_bottom_start_m = pin_z0;
  MeshWall pin;
  const double lead_run = front_h / std::tan(c.lead_angle_deg * M_PI / 180.0);
  if (lead_run > 0.9 * feed) throw ConfigError("cell.feed_length_diameters", "the feed zone must be longer than the pin's chamfer (pin.front_height_diameters / tan(pin.leading_face_angle_deg))");
  pin.mesh = make_pin_mesh(L, W, front_h, c.lead_angle_deg >= 90.0 ? 0.0 : lead_run, pin_z0, cell.nx, cell.ny, nz, "pin");
  pin.mesh.material = c.setup.materials.material(c.pin_material).name;
  pin.material = c.pin_material;
  pin.one_sided = true;
  pin.load_controlled = true;
  pin.applied_force_z_N = -c.pressure_Pa * cell.face_area_m2;
  pin.dashpot_N_s_m = c.dashpot_N_s_m;
  const double slice_mass = c.setup.materials.material(c.pin_material).density_kg_m3 * L * W * c.height_m;
  pin.mass_kg = c.mass_kg > 0 ? c.mass_kg : slice_mass;
  pin.gravity_on_mesh = false;  // the lab load is the dead weight + lever: all of it is in p A
  cell.pin_mesh = sys.add_mesh(std::move(pin));
  sys.validate_pairs();
  // The pin must never touch the disc (checked in the stages); the pair is still required so a
  // config states what would meet if the layer were squeezed out.
  sys.materials().require_pair(c.pin_material, c.disc_material);
  return cell;
}

double face_volume_m3(const MeshWall& pin, const PinCell& cell) {
  double s = 0;
  for (int t = 0; t < pin.mesh.triangle_count(); ++t)
    if (is_pin_face_triangle(t, cell.nx, cell.ny)) s += pin.wear.wear_volume_m3[t];
  return s;
}

}  // namespace regocal::pin_on_disc
