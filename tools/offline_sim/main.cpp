// pdr-sim: offline simulation of a scenario with one or all controller kinds.
//
//   pdr-sim SCENARIO.yaml [--controller NAME|all] [--csv FILE] [--json FILE] [--plot FILE.png]
//           [--set key.path=value]... [--check]
//
// Exit status: 0 success; 2 bad input (CLI flags, scenario keys, or a single controller that
// refuses its design); 1 anything else (an output file that cannot be written, gnuplot missing
// or failing). --check validates the scenario and builds what the run would build (controllers,
// retuner, plant, disturbance, certificates) without simulating, with the same exit status.
#include <cstdio>
#include <iostream>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "config/scenario_loader.hpp"
#include "control/design.hpp"
#include "offline_sim/plot.hpp"
#include "offline_sim/report.hpp"
#include "offline_sim/simulation.hpp"

namespace {

constexpr int kExitBadInput = 2;
constexpr int kExitFailure = 1;
// --csv keeps every sample's trace in memory (15 doubles and a flag, 121 bytes) until the file is
// written: 1e7 samples are 1.1 GiB. A scenario may ask for 1e9 (std::bad_alloc, exit 1).
constexpr double kMaxCsvSamples = 1e7;

// A single controller's refused design: one line naming the section, where it came from and every
// --set (config::design_refused), and the bad-input status.
int refuse(const pdr::config::Scenario& sc, const pdr::sim::RunResult& run) {
  std::cerr << "pdr-sim: " << pdr::config::design_refused(sc.design_origin, run.refused_key, run.controller, run.refusal).what()
            << "\n";
  return kExitBadInput;
}

constexpr std::string_view kUsage =
    "usage: pdr-sim SCENARIO.yaml [--controller NAME|all] [--csv FILE] [--json FILE] [--plot FILE.png]\n"
    "               [--set key.path=value]... [--check]\n"
    "  --controller  pi | smith | astrom | proposed | proposed-lag | all (default: the scenario's controller.kind)\n"
    "  --csv FILE    trace, one row per sample: [controller,]t_s,r,y,u,d,e,u2,y_m,y_1,y_3,u_1,u_m,q,\n"
    "                u_requested,r_minus_y,saturated (the controller column when several runs share the file)\n"
    "  --json FILE   metrics, design and certificate: one object, or a list with --controller all\n"
    "  --plot FILE   PNG of r, y (top) and u (bottom) per controller, drawn by gnuplot\n"
    "  --set K=V     override a scenario key before validation, e.g. --set controller.lambda=0.6\n"
    "  --check       validate the scenario and build the controllers (stability checks, retuner,\n"
    "                certificate) without simulating: exit 0 valid, 2 invalid\n";

struct Cli {
  std::string scenario;
  std::optional<std::string> controller;
  std::optional<std::string> csv, json, plot;
  std::vector<std::string> overrides;
  bool help = false;
  bool check = false;
};

struct CliError {
  std::string message;
};

Cli parse_cli(int argc, char** argv) {
  Cli cli;
  const std::vector<std::string> args(argv + 1, argv + argc);
  for (std::size_t i = 0; i < args.size(); ++i) {
    std::string arg = args[i];
    if (arg == "-h" || arg == "--help") {
      cli.help = true;
      continue;
    }
    if (arg == "--check") {
      cli.check = true;
      continue;
    }
    if (arg.rfind("--", 0) != 0 || arg == "--") {
      if (!cli.scenario.empty()) throw CliError{"unexpected argument '" + arg + "' (one scenario file only)"};
      cli.scenario = arg;
      continue;
    }
    std::optional<std::string> value;
    if (const std::size_t eq = arg.find('='); eq != std::string::npos) {
      value = arg.substr(eq + 1);
      arg = arg.substr(0, eq);
    }
    auto take = [&]() -> std::string {
      if (value) return *value;
      if (i + 1 >= args.size()) throw CliError{arg + " needs a value"};
      return args[++i];
    };
    if (arg == "--controller") cli.controller = take();
    else if (arg == "--csv") cli.csv = take();
    else if (arg == "--json") cli.json = take();
    else if (arg == "--plot") cli.plot = take();
    else if (arg == "--set") cli.overrides.push_back(take());
    else throw CliError{"unknown option '" + arg + "'"};
  }
  if (!cli.help && cli.scenario.empty()) throw CliError{"no scenario file given"};
  for (const auto* out : {&cli.csv, &cli.json, &cli.plot})
    if (*out && (*out)->empty()) throw CliError{"an output file name must not be empty"};
  return cli;
}

int run(int argc, char** argv) {
  using namespace pdr;
  Cli cli;
  try {
    cli = parse_cli(argc, argv);
  } catch (const CliError& e) {
    std::cerr << "pdr-sim: " << e.message << "\n" << kUsage;
    return kExitBadInput;
  }
  if (cli.help) {
    std::cout << kUsage;
    return 0;
  }

  config::Scenario sc;
  try {
    sc = config::load_scenario(cli.scenario, cli.overrides);
  } catch (const config::ConfigError& e) {
    std::cerr << "pdr-sim: " << e.what() << "\n";
    return kExitBadInput;
  }

  std::vector<control::ControllerKind> kinds;
  const bool all = cli.controller && *cli.controller == "all";
  if (all) {
    kinds.assign(std::begin(control::kAllControllerKinds), std::end(control::kAllControllerKinds));
  } else if (cli.controller) {
    const auto k = control::parse_controller_kind(*cli.controller);
    if (!k) {
      std::cerr << "pdr-sim: --controller " << *cli.controller
                << ": unknown controller; allowed: pi, smith, astrom, proposed, proposed-lag, all\n";
      return kExitBadInput;
    }
    kinds.push_back(*k);
  } else {
    kinds.push_back(sc.controller.kind);
  }

  if (cli.csv && static_cast<double>(sc.samples()) > kMaxCsvSamples) {
    char bytes[32];
    std::snprintf(bytes, sizeof bytes, "%.3g", static_cast<double>(sc.samples()) * 121.0 / (1 << 30));
    std::cerr << "pdr-sim: --csv " << *cli.csv << ": duration_s * sample_rate_hz = " << sc.samples()
              << " samples, whose trace the CSV keeps in memory (" << bytes
              << " GiB); allowed: at most 1e7 samples with --csv (a shorter duration_s or a lower sample_rate_hz; "
                 "--plot and --json keep no such trace)\n";
    return kExitBadInput;
  }

  sim::RunOptions options;
  if (cli.check) {
    // What the run would build, without its sample loop; the same refusals, the same exit status.
    options.setup_only = true;
    const std::vector<sim::RunResult> runs = sim::simulate_all(sc, kinds, options, 1);
    if (!all && runs.front().refused) return refuse(sc, runs.front());
    for (const sim::RunResult& r : runs) {
      std::cout << "pdr-sim: " << cli.scenario << ": " << r.controller << ": ";
      if (r.refused) std::cout << "refused: " << r.refusal << "\n";
      else std::cout << "valid (max |H| = " << r.certificate.max_abs_h << ", admissible |Delta| < "
                     << r.certificate.admissible_delta << ")\n";
    }
    return 0;
  }

  if (cli.plot) {
    try {
      sim::require_gnuplot();
    } catch (const sim::PlotError& e) {
      std::cerr << "pdr-sim: " << e.what() << "\n";
      return kExitFailure;
    }
  }

  options.trace = cli.csv || cli.plot;
  // CSV gets every sample; a plot alone needs no more than kMaxPlotPoints per curve.
  const std::size_t n = sc.samples();
  options.trace_decimation = cli.csv ? 1 : std::max<std::size_t>(1, (n + sim::kMaxPlotPoints - 1) / sim::kMaxPlotPoints);
  // Independent runs share the cores; one run is one thread either way.
  const std::vector<sim::RunResult> runs = sim::simulate_all(sc, kinds, options, all ? 0u : 1u);

  if (!all && runs.front().refused) return refuse(sc, runs.front());

  sim::print_header(std::cout, sc, runs);
  sim::print_table(std::cout, runs);
  sim::print_timing(std::cout, sc, runs);

  try {
    if (cli.csv) sim::write_csv(*cli.csv, runs);
    if (cli.json) sim::write_json(*cli.json, sc, runs, all);
    if (cli.plot) sim::write_plot(*cli.plot, sc, runs);
  } catch (const std::exception& e) {
    std::cerr << "pdr-sim: " << e.what() << "\n";
    return kExitFailure;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  // The only catch-all: anything unexpected is reported and ends the program with status 1.
  try {
    return run(argc, argv);
  } catch (const std::exception& e) {
    std::cerr << "pdr-sim: error: " << e.what() << "\n";
    return kExitFailure;
  } catch (...) {
    std::cerr << "pdr-sim: error: unknown exception\n";
    return kExitFailure;
  }
}
