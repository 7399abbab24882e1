// Linear normal spring of docs/study.md §2: f_n^e = k_n * overlap (N), k_n in N/m. The normal
// dashpot gamma_n (N s/m) is integrated by the stable dissipative step
// (integrate/dissipative_step). Reference: Cundall & Strack, Geotechnique 29 (1979) 47.
#pragma once

namespace granudrum {

struct LinearNormal {
  double k_n = 100.0; ///< N/m

  double force(double overlap) const { return k_n * overlap; } // f_n^e = k_n overlap
  double stiffness() const { return k_n; }
  /// Energy stored in the spring (J): k_n overlap^2 / 2.
  double energy(double overlap) const { return 0.5 * k_n * overlap * overlap; }
};

} // namespace granudrum
