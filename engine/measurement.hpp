// What one sample of the flow measures (simulation units). Stress tensors are pressure-like
// (compressive positive): P_ab = (1/V) [sum_contacts r_ij,a F_ij,b + sum_i m c_a c_b].
#pragma once
#include <array>

namespace regimemap::engine {

using Tensor3 = std::array<double, 9>;  // row-major a*3+b

struct Sample {
  double time = 0;
  double strain = 0;             // shear strain since the start of the shear phase
  Tensor3 pressure_contact{};    // contact (virial) part
  Tensor3 pressure_streaming{};  // streaming (kinetic) part, from velocities relative to u(y)
  double coordination = 0;       // 2 contacts / N
  double overlap_mean = 0;       // mean overlap / d over contacts
  double overlap_max = 0;
  double contact_force_mean = 0;    // mean repulsive normal load per contact
  double sliding_fraction = 0;      // contacts at the Coulomb limit / contacts
  double granular_temperature = 0;  // sum m |c|^2 / (3 sum m)
  double kinetic_energy = 0;        // lab frame, translational
  double rotational_energy = 0;
  double elastic_energy = 0;
  long contacts = 0;
  double nu = 0;      // solid fraction
  double box_ly = 0;  // cell height (changes under controlled stress)
  // contact-end events since the previous sample
  double contact_time_ratio_sum = 0;  // sum of t_c / T_bc
  long contact_events = 0;
};

}  // namespace regimemap::engine
