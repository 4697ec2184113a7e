// pdr-identify: the model of an axis from a recording of its input and output — a step or bump
// test, or a relay experiment — by output-error least squares (docs/commissioning.md).
//
//   pdr-identify RECORD.csv [--time COL] [--input COL] [--output COL] [--from S] [--to S]
//                [--structure fopdt|ipdt] [--max-dead-time S] [--lines auto|none|F1,F2,...]
//                [--warmup S] [--u0 U] [--relay U0,D_HIGH,D_LOW,HYSTERESIS,Y_REF] [--plot FILE.png] [--yaml FILE]
//                [--tune PDRD.yaml [--margin M] [--set KEY=VALUE]... [--tuning TAU,SIGMA,A,B]]
//
// Prints each parameter with its standard deviation, the fit (NRMSE), the residuals' whiteness and
// the config's model: block. Exit status: 0 a fit; 3 no fit (the record cannot tell the model), or
// with --tune no robust λ; 2 bad input (CLI, record); 1 output failures.
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "analysis/robust_tuning.hpp"
#include "config/daemon_config.hpp"
#include "offline_sim/identify.hpp"
#include "offline_sim/plot.hpp"

int main(int argc, char** argv) {
  pdr::sim::IdentifyCommand cmd;
  try {
    cmd = pdr::sim::parse_identify_command(std::vector<std::string>(argv + 1, argv + argc));
  } catch (const pdr::sim::UsageError& e) {
    std::cerr << "pdr-identify: " << e.what() << "\n" << pdr::sim::kIdentifyUsage;
    return 2;
  }
  if (cmd.help) {
    std::cout << pdr::sim::kIdentifyUsage;
    return 0;
  }
  const std::string& record_path = cmd.record_path;
  const std::string& plot = cmd.plot;
  const std::string& yaml = cmd.yaml;
  const std::string& tune = cmd.tune;
  const pdr::sim::RecordColumns& cols = cmd.columns;
  const pdr::sim::IdentifyOptions& opt = cmd.options;
  const pdr::analysis::LambdaSettings& lambda = cmd.lambda;
  if (!plot.empty()) {
    try {
      pdr::sim::require_gnuplot();
    } catch (const pdr::sim::PlotError& e) {
      std::cerr << "pdr-identify: " << e.what() << "\n";
      return 2;
    }
  }

  pdr::config::DaemonConfig daemon;
  if (!tune.empty()) {
    try {
      daemon = pdr::config::load_daemon_config(tune, cmd.tune_overrides);
      if (cmd.tuning) {
        daemon.controller.tau_s = (*cmd.tuning)[0];
        daemon.controller.sigma_s = (*cmd.tuning)[1];
        daemon.controller.q_a = (*cmd.tuning)[2];
        daemon.controller.q_b = (*cmd.tuning)[3];
      }
    } catch (const std::exception& e) {
      std::cerr << "pdr-identify: --tune " << tune << ": " << e.what() << "\n";
      return 2;
    }
  }
  pdr::sim::IoRecord rec;
  try {
    rec = pdr::sim::read_record(record_path, cols);
  } catch (const pdr::sim::RecordError& e) {
    std::cerr << "pdr-identify: " << e.what() << "\n";
    return 2;
  }
  const pdr::sim::Identification id = pdr::sim::identify(rec, opt);
  std::cout << record_path << ": " << rec.t.size() << " samples at Ts = " << rec.ts_s << " s";
  if (rec.filled) std::cout << " (" << rec.filled << " missing rows filled)";
  std::cout << "\n" << id.report();
  const auto status = id.fit.status;
  if (status != pdr::analysis::FitStatus::Converged && status != pdr::analysis::FitStatus::MaxIterations) {
    std::cerr << "pdr-identify: no model: " << pdr::analysis::to_string(status) << "\n";
    return 3;
  }
  int rc = 0;
  if (!tune.empty()) {
    const pdr::analysis::LambdaChoice ch = pdr::analysis::choose_lambda(daemon.controller, id.fit, lambda);
    std::cout << ch.report() << "\n";
    if (ch.found) std::cout << "controller: {lambda: " << ch.lambda_s << "}  # with the model above, in " << tune << "\n";
    else rc = 3;
  }
  if (!yaml.empty()) {
    std::ofstream out(yaml);
    out << id.fit.yaml() << "\n";
    if (!out) {
      std::cerr << "pdr-identify: cannot write " << yaml << "\n";
      rc = 1;
    }
  }
  if (!plot.empty()) {
    try {
      pdr::sim::write_identification_plot(plot, record_path, rec, id);
      std::cout << "plot: " << plot << "\n";
    } catch (const pdr::sim::PlotError& e) {
      std::cerr << "pdr-identify: " << e.what() << "\n";
      rc = 1;
    }
  }
  return rc;
}
