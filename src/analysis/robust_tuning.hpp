#pragma once
/// @file
/// choose_lambda: λ for an identified model from the robust-stability certificate, not a rule of
/// thumb. The identified model is Pm e^{-Ls} with each parameter's σ (analysis/model_fit.hpp); the
/// true axis lies, with the usual confidence, in the box of ±3σ around it. For a parameter set p of
/// that box the multiplicative error against the model is
///   Δ_p(jω) = P_p(jω)/Pm(jω) − 1         (P_p = K_p e^{-L_p s}/(T_p s + 1), or K_p e^{-L_p s}/s)
/// and the loop of Fig. 4 stays stable for it when |Δ_p(jω)| |H(jω)| < 1 at every ω
/// (control/robustness.hpp: H for the controller as realized). choose_lambda() builds the controller
/// for λ on a grid from small (fast) to large (slow), evaluates
///   m(λ) = max_ω max_p |Δ_p(jω) H_λ(jω)|     over the box's 8 (IPDT: 4) corners and its centre's
///                                            axes (certify()'s grid and refinement)
/// and returns the smallest λ with m(λ) · margin < 1. Robust stability to the identified
/// uncertainty is one limit on λ; the valve's rate and the noise the controller passes on are others,
/// which the grid's lower end (L/10) stands for. Every other setting of the design (kind, τ,
/// Q, F_LP, β, φ, limits) is kept. Non-RT.

#include <string>
#include <vector>

#include "analysis/model_fit.hpp"
#include "control/design.hpp"

namespace pdr::analysis {

struct LambdaSettings {
  double margin = 1.5;            ///< m(λ) must be below 1/margin
  double sigmas = 3.0;            ///< the box: ± this many σ
  double lambda_min_s = 0.0;      ///< grid start; 0: L/10
  double lambda_max_s = 0.0;      ///< grid end; 0: 5 L (IPDT and FOPDT alike)
  int grid = 40;                  ///< log-spaced points
};

struct LambdaChoice {
  bool found = false;
  bool at_grid_start = false;      ///< found at the grid's first λ: the uncertainty does not limit λ there
  double lambda_s = 0.0;           ///< the smallest λ that passes (found), else the grid's best
  double worst = 0.0;              ///< m(λ) there
  double omega_at_worst_rad_s = 0.0;
  double nominal_admissible = 0.0; ///< the nominal certificate's 1/max|H| at that λ
  struct Row {
    double lambda_s, worst;
    bool designed;  ///< false: the design refused this λ (not internally stable)
  };
  std::vector<Row> table;          ///< every λ tried, in order
  std::string report() const;
};

/// `base` with the fitted model in place of its own; λ chosen as above.
LambdaChoice choose_lambda(const control::Design& base, const ModelFit& fit, const LambdaSettings& settings);

}  // namespace pdr::analysis
