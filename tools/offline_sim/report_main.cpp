// pdr-report: the Table-1 comparison of runs recorded by pdrd over CAN (its --trace files), next to
// what pdr-sim predicts for the same scenario, and a plot of the recorded runs.
//
//   pdr-report SCENARIO.yaml --run KIND=TRACE.csv [--run KIND=TRACE.csv]... [--set key=value]...
//              [--predict] [--plot FILE.png] [--json FILE]
//
// The scenario gives the metric windows, Ts and (for --predict) the plant and disturbance the
// emulator ran (tools/e2e/pair.sh runs pdr-plant at the loop's rate, one plant step per SYNC, so its
// disturbance is the very realization pdr-sim generates); each prediction holds the controller for
// as many samples as pdrd did before its encoder was online. Exit status: 0; 2 bad input (CLI, scenario, trace); 1 output failures.
#include <cmath>
#include <exception>
#include <fstream>
#include <iostream>
#include <string>
#include <thread>
#include <vector>

#include "config/scenario_loader.hpp"
#include "offline_sim/plot.hpp"
#include "offline_sim/report.hpp"
#include "offline_sim/simulation.hpp"
#include "offline_sim/trace_import.hpp"

namespace {

constexpr const char* kUsage =
    "usage: pdr-report SCENARIO.yaml --run KIND=TRACE.csv [--run KIND=TRACE.csv]... [--set key=value]...\n"
    "                  [--predict] [--plot FILE.png] [--json FILE]\n"
    "  --run      a pdrd --trace file (one row per cycle) and the controller kind it ran\n"
    "  --predict  also simulate the scenario with the same kinds (pdr-sim), each starting like its recorded\n"
    "             run (controller held until pdrd's first controlled cycle), and print both ripple factors\n";

const pdr::sim::RunResult* find(const std::vector<pdr::sim::RunResult>& runs, pdr::control::ControllerKind k) {
  for (const auto& r : runs)
    if (r.kind == k && !r.refused) return &r;
  return nullptr;
}

double factor(const std::vector<pdr::sim::RunResult>& runs) {
  const auto* a = find(runs, pdr::control::ControllerKind::Astrom);
  const pdr::sim::RunResult* p = find(runs, pdr::control::ControllerKind::Proposed);
  if (!p) p = find(runs, pdr::control::ControllerKind::ProposedLag);
  if (!a || !p || !(p->metrics.ripple_rms > 0.0)) return std::nan("");
  return a->metrics.ripple_rms / p->metrics.ripple_rms;
}

std::string metrics_json(const pdr::sim::RunResult& r) {
  const auto& m = r.metrics;
  char buf[600];
  std::snprintf(buf, sizeof buf,
                "{\"ise\": %.6g, \"iae\": %.6g, \"itae\": %.6g, \"ripple_rms\": %.6g, \"ripple_halfpp\": %.6g, "
                "\"ripple_mean\": %.6g, \"samples\": %zu, \"steady_samples\": %zu, \"hold_samples\": %zu}",
                m.ise, m.iae, m.itae, m.ripple_rms, m.ripple_halfpp, m.ripple_mean, r.samples, m.steady_samples,
                r.hold_samples);
  return buf;
}

}  // namespace

int main(int argc, char** argv) {
  std::string scenario_path, plot, json;
  std::vector<std::string> overrides;
  std::vector<std::pair<pdr::control::ControllerKind, std::string>> runs_in;
  bool predict = false;
  const std::vector<std::string> args(argv + 1, argv + argc);
  for (std::size_t i = 0; i < args.size(); ++i) {
    const std::string& a = args[i];
    auto value = [&]() -> std::string {
      if (i + 1 >= args.size()) {
        std::cerr << "pdr-report: " << a << " needs a value\n" << kUsage;
        std::exit(2);
      }
      return args[++i];
    };
    if (a == "--run") {
      const std::string v = value();
      const auto eq = v.find('=');
      const auto kind = eq == std::string::npos ? std::nullopt : pdr::control::parse_controller_kind(v.substr(0, eq));
      if (!kind) {
        std::cerr << "pdr-report: --run " << v << ": expected KIND=TRACE.csv with KIND pi|smith|astrom|proposed|proposed-lag\n";
        return 2;
      }
      runs_in.emplace_back(*kind, v.substr(eq + 1));
    } else if (a == "--set") overrides.push_back(value());
    else if (a == "--predict") predict = true;
    else if (a == "--plot") plot = value();
    else if (a == "--json") json = value();
    else if (a == "-h" || a == "--help") {
      std::cout << kUsage;
      return 0;
    } else if (a.rfind("--", 0) != 0 && scenario_path.empty()) scenario_path = a;
    else {
      std::cerr << "pdr-report: unexpected argument '" << a << "'\n" << kUsage;
      return 2;
    }
  }
  if (scenario_path.empty() || runs_in.empty()) {
    std::cerr << kUsage;
    return 2;
  }
  pdr::config::Scenario sc;
  std::vector<pdr::sim::RunResult> measured, predicted;
  try {
    sc = pdr::config::load_scenario(scenario_path, overrides);
    for (const auto& [kind, path] : runs_in) measured.push_back(pdr::sim::import_trace(path, kind, sc));
  } catch (const pdr::config::ConfigError& e) {
    std::cerr << "pdr-report: " << e.what() << "\n";
    return 2;
  } catch (const pdr::sim::TraceError& e) {
    std::cerr << "pdr-report: " << e.what() << "\n";
    return 2;
  }
  std::cout << "measured over CAN (pdrd traces; ISE/IAE/ITAE over " << sc.metrics.from_s << "-" << sc.metrics.to_s
            << " s, ripple from " << sc.metrics.steady_from_s << " s):\n";
  pdr::sim::print_table(std::cout, measured);
  if (predict) {
    // Each prediction starts the way its recorded run did: pdrd holds the controller on the safe
    // command until the encoder has delivered safety.recovery_cycles frames, then steps bumplessly
    // (C's integrator aligned with the held command). pdr-sim does the same for as many samples.
    predicted.resize(measured.size());
    std::vector<std::exception_ptr> errors(measured.size());
    std::vector<std::thread> workers;
    for (std::size_t i = 0; i < measured.size(); ++i) {
      workers.emplace_back([&, i] {
        try {
          pdr::sim::RunOptions o;
          o.certificate = false;
          o.hold_samples = measured[i].hold_samples;
          o.hold_u = measured[i].hold_u;
          predicted[i] = pdr::sim::simulate(sc, measured[i].kind, o);
        } catch (...) {
          errors[i] = std::current_exception();
        }
      });
    }
    for (std::thread& w : workers) w.join();
    for (const std::exception_ptr& e : errors)
      if (e) std::rethrow_exception(e);
    std::cout << "\npredicted by pdr-sim for the same scenario, each starting like its recorded run:\n";
    pdr::sim::print_table(std::cout, predicted);
    for (const auto& m : measured)
      std::cout << "  " << m.controller << ": controller held on u = " << m.hold_u << " for the first "
                << m.hold_samples << " samples (" << static_cast<double>(m.hold_samples) * sc.ts_s()
                << " s), as pdrd did before the encoder was online\n";
  }
  const double fm = factor(measured), fp = predict ? factor(predicted) : std::nan("");
  if (std::isfinite(fm)) {
    std::cout << "\nsteady ripple rms, astrom / proposed: measured " << fm << "x";
    if (std::isfinite(fp)) std::cout << ", predicted " << fp << "x (measured/predicted " << fm / fp << ")";
    std::cout << "\n";
  }
  int rc = 0;
  if (!json.empty()) {
    std::ofstream out(json);
    out << "{\"measured\": {";
    for (std::size_t i = 0; i < measured.size(); ++i)
      out << (i ? ", " : "") << "\"" << measured[i].controller << "\": " << metrics_json(measured[i]);
    out << "}, \"predicted\": {";
    for (std::size_t i = 0; i < predicted.size(); ++i)
      out << (i ? ", " : "") << "\"" << predicted[i].controller << "\": " << metrics_json(predicted[i]);
    out << "}, \"ripple_factor\": {\"measured\": " << (std::isfinite(fm) ? std::to_string(fm) : "null")
        << ", \"predicted\": " << (std::isfinite(fp) ? std::to_string(fp) : "null") << "}}\n";
    if (!out) {
      std::cerr << "pdr-report: cannot write " << json << "\n";
      rc = 1;
    }
  }
  if (!plot.empty()) {
    try {
      pdr::sim::write_plot(plot, sc, measured);
      std::cout << "plot: " << plot << "\n";
    } catch (const std::exception& e) {
      std::cerr << "pdr-report: " << e.what() << "\n";
      rc = 1;
    }
  }
  return rc;
}
