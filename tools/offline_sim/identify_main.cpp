// pdr-identify: the model of an axis from a recording of its input and output — a step or bump
// test, or a relay experiment — by output-error least squares (docs/commissioning.md).
//
//   pdr-identify RECORD.csv [--time COL] [--input COL] [--output COL] [--from S] [--to S]
//                [--structure fopdt|ipdt] [--max-dead-time S]
//                [--relay U0,D_HIGH,D_LOW,HYSTERESIS,Y_REF] [--plot FILE.png] [--yaml FILE]
//                [--tune PDRD.yaml [--margin M]]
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

namespace {

constexpr const char* kUsage =
    "usage: pdr-identify RECORD.csv [--time COL] [--input COL] [--output COL] [--from S] [--to S]\n"
    "                    [--structure fopdt|ipdt] [--max-dead-time S]\n"
    "                    [--relay U0,D_HIGH,D_LOW,HYSTERESIS,Y_REF] [--plot FILE.png] [--yaml FILE]\n"
    "                    [--tune PDRD.yaml [--margin M]]\n"
    "  RECORD.csv     a CSV with a header: pdrd --trace, pdrctl record, or any (t_s, u, y by default)\n"
    "  --time/--input/--output  the columns of t (s), the command u and the measured y\n"
    "  --from/--to    the stretch of the record to fit (s); it must start at rest\n"
    "  --structure    fopdt (default) or ipdt (an integrating axis)\n"
    "  --relay        the record is a relay experiment with these settings: its limit-cycle relations\n"
    "                 start the fit and are its cross-check\n"
    "  --plot         a PNG of y, the fitted response and u (needs gnuplot-nox)\n"
    "  --yaml         write the model: block to FILE\n"
    "  --tune         the controller of PDRD.yaml with the identified model: the smallest λ whose loop stays\n"
    "                 stable over the model's ±3σ uncertainty with the margin M (default 1.5)\n";

[[noreturn]] void usage_error(const std::string& what) {
  std::cerr << "pdr-identify: " << what << "\n" << kUsage;
  std::exit(2);
}

double number(const std::string& option, const std::string& v) {
  char* end = nullptr;
  const double x = std::strtod(v.c_str(), &end);
  if (end == v.c_str() || *end != '\0' || !std::isfinite(x)) usage_error(option + " " + v + ": not a finite number");
  return x;
}

}  // namespace

int main(int argc, char** argv) {
  std::string record_path, plot, yaml, tune;
  pdr::analysis::LambdaSettings lambda;
  pdr::sim::RecordColumns cols;
  pdr::sim::IdentifyOptions opt;
  const std::vector<std::string> args(argv + 1, argv + argc);
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    const auto value = [&]() -> std::string {
      if (i + 1 >= args.size()) usage_error(a + " needs a value");
      return args[++i];
    };
    if (a == "--help" || a == "-h") {
      std::cout << kUsage;
      return 0;
    }
    if (a == "--time") cols.time = value();
    else if (a == "--input") cols.input = value();
    else if (a == "--output") cols.output = value();
    else if (a == "--from") cols.from_s = number(a, value());
    else if (a == "--to") cols.to_s = number(a, value());
    else if (a == "--max-dead-time") {
      opt.fit.max_dead_time_s = number(a, value());
      if (!(opt.fit.max_dead_time_s > 0.0)) usage_error("--max-dead-time must be > 0");
    } else if (a == "--structure") {
      const std::string s = value();
      if (s == "fopdt") opt.fit.structure = pdr::analysis::ModelStructure::Fopdt;
      else if (s == "ipdt") opt.fit.structure = pdr::analysis::ModelStructure::Ipdt;
      else usage_error("--structure " + s + ": fopdt or ipdt");
    } else if (a == "--relay") {
      std::stringstream ss(value());
      std::string cell;
      std::vector<double> v;
      while (std::getline(ss, cell, ',')) v.push_back(number("--relay", cell));
      if (v.size() != 5) usage_error("--relay needs U0,D_HIGH,D_LOW,HYSTERESIS,Y_REF (5 numbers)");
      if (!(v[1] > 0.0) || !(v[2] > 0.0) || !(v[3] >= 0.0)) usage_error("--relay: D_HIGH, D_LOW > 0 and HYSTERESIS >= 0");
      opt.relay = pdr::analysis::RelaySettings{.u0 = v[0], .d_high = v[1], .d_low = v[2], .hysteresis = v[3], .y_ref = v[4]};
    } else if (a == "--tune") tune = value();
    else if (a == "--margin") {
      lambda.margin = number(a, value());
      if (!(lambda.margin >= 1.0)) usage_error("--margin must be >= 1");
    } else if (a == "--plot") plot = value();
    else if (a == "--yaml") yaml = value();
    else if (!a.empty() && a[0] == '-') usage_error("unknown option " + a);
    else if (record_path.empty()) record_path = a;
    else usage_error("one record only (" + a + ")");
  }
  if (record_path.empty()) usage_error("no record given");
  if (opt.relay && opt.fit.structure != pdr::analysis::ModelStructure::Fopdt)
    usage_error("--relay identifies a FOPDT (--structure fopdt)");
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
      daemon = pdr::config::load_daemon_config(tune, {});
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
