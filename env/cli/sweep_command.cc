// wheelgait sweep: the first-return maps of Figs. 3 and 4 over a theta-dot-1^(1) x T_set grid.
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <map>
#include <string>

#include "cli/commands.h"
#include "cli/options.h"
#include "wheelgait/analysis.h"

namespace wheelgait::cli {
namespace {

constexpr Outcome kOutcomes[] = {Outcome::kImpact, Outcome::kEarlyContact,   Outcome::kLiftOff,
                                 Outcome::kFall,   Outcome::kScuff,          Outcome::kTimeout,
                                 Outcome::kSlip,   Outcome::kNumericalError, Outcome::kStepLimit};

// A progress bar on stderr, redrawn when the percentage changes.
class ProgressBar {
 public:
  void operator()(std::size_t done, std::size_t total) {
    const int percent = static_cast<int>(100 * done / total);
    if (percent == last_ && done != total) return;
    last_ = percent;
    constexpr int kWidth = 40;
    const int filled = percent * kWidth / 100;
    std::fprintf(stderr, "\r[%s%s] %3d%% %zu/%zu", std::string(filled, '#').c_str(),
                 std::string(kWidth - filled, ' ').c_str(), percent, done, total);
    if (done == total) std::fputc('\n', stderr);
    std::fflush(stderr);
  }

 private:
  int last_ = -1;
};

}  // namespace

int sweep(int argc, char** argv) {
  ModelOptions model_options;
  model_options.early_contact = "fail";  // the paper's condition (iii)
  // Defaults: a 100 x 100 grid around the walkable band of Fig. 3(a) at α = 0.5 (the text gives
  // no axis ranges); it holds the Table II fixed point (1.175852, 1.12842).
  SweepGrid grid{{1.0, 1.3, 100}, {1.0, 1.4, 100}};
  double dtheta_minus = 1.5;
  int threads = 2;
  std::string out_path;
  bool no_progress = false, json = false;
  OptionParser parser(
      "sweep",
      "One stride per point of a grid of theta-dot-1^(1) (the post-impact stance rate after the\n"
      "impact of the Eq. (20) start) by T_set: theta-dot-1^(2) - theta-dot-1^(1) and the outcome\n"
      "of the stride, as in the paper's Fig. 3; with --dtheta-minus a single line against T_set,\n"
      "as in Fig. 4. Early contacts count as failures here by default (--early-contact fail, the\n"
      "paper's condition iii). Prints how many points fall in each outcome; --out writes every\n"
      "point to a CSV (the same bytes whatever --threads).");
  model_options.add_to(&parser);
  parser.add_double("dtheta1-min", &grid.dtheta1_first.min, "theta-dot-1^(1) from [rad/s] (1.0)");
  parser.add_double("dtheta1-max", &grid.dtheta1_first.max, "theta-dot-1^(1) to [rad/s] (1.3)");
  parser.add_int("dtheta1-n", &grid.dtheta1_first.n, "theta-dot-1^(1) points (100)");
  parser.add_double("tset-min", &grid.T_set.min, "T_set from [s] (1.0)");
  parser.add_double("tset-max", &grid.T_set.max, "T_set to [s] (1.4)");
  parser.add_int("tset-n", &grid.T_set.n, "T_set points (100)");
  parser.add_double("dtheta-minus", &dtheta_minus,
                    "Fig. 4: one line at this Eq. (20) rate instead of the dtheta1 axis");
  parser.add_int("threads", &threads, "worker threads (default 2)");
  parser.add_string("out", &out_path, "write every point to this CSV file");
  parser.add_flag("no-progress", &no_progress, "no progress bar (it is shown on a terminal)");
  parser.add_flag("json", &json, "print the summary as one JSON object");
  if (!parser.parse(argc, argv)) return 0;
  model_options.finish();
  if (parser.given("dtheta-minus") &&
      (parser.given("dtheta1-min") || parser.given("dtheta1-max") || parser.given("dtheta1-n")))
    throw UsageError("--dtheta-minus and the --dtheta1-* axis are exclusive");
  if (threads < 1) throw UsageError("--threads must be >= 1");
  const Model model(model_options.params);
  if (parser.given("dtheta-minus")) {
    try {
      const double first = paper_start_post_impact(model, dtheta_minus)[2];
      grid.dtheta1_first = {first, first, 1};
    } catch (const std::invalid_argument& e) {
      throw UsageError(std::string("--dtheta-minus: ") + e.what());
    }
  }
  try {
    grid.validate();
  } catch (const std::invalid_argument& e) {
    throw UsageError(e.what());
  }
  std::ofstream csv;
  if (!out_path.empty()) {
    csv.open(out_path);
    if (!csv) throw UsageError("--out: cannot write '" + out_path + "'");
  }

  const ReturnMap map(model, model_options.sim);
  ThreadPool pool(threads);
  ProgressBar bar;
  const bool show_progress = !no_progress && isatty(fileno(stderr));
  const auto t0 = std::chrono::steady_clock::now();
  const std::vector<SweepPoint> points = show_progress
                                             ? sweep_first_return(map, grid, pool, std::ref(bar))
                                             : sweep_first_return(map, grid, pool);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  if (!out_path.empty()) {
    csv << "dtheta1_1,tset,outcome,early_contact,dtheta1_2,difference,period,fz_min\n";
    char line[320];
    for (const SweepPoint& p : points) {
      std::snprintf(line, sizeof line, "%.17g,%.17g,%s,%d,%.17g,%.17g,%.17g,%.17g\n",
                    p.dtheta1_first, p.T_set, std::string(to_string(p.outcome)).c_str(),
                    p.early_contact ? 1 : 0, p.dtheta1_second, p.difference, p.period, p.fz_min);
      csv << line;
    }
    csv.close();
    if (!csv) throw UsageError("--out: error writing '" + out_path + "'");
  }

  std::map<Outcome, long> counts;
  long flagged_early = 0;
  const SweepPoint* closest = nullptr;  // the walking point nearest a fixed point
  for (const SweepPoint& p : points) {
    ++counts[p.outcome];
    if (p.outcome == Outcome::kImpact && p.early_contact) ++flagged_early;
    if (p.outcome == Outcome::kImpact &&
        (!closest || std::abs(p.difference) < std::abs(closest->difference)))
      closest = &p;
  }
  if (json) {
    std::printf("{\"points\": %zu, \"threads\": %d, \"seconds\": %.6g, \"counts\": {",
                points.size(), threads, seconds);
    bool first = true;
    for (Outcome o : kOutcomes) {
      std::printf("%s\"%s\": %ld", first ? "" : ", ", std::string(to_string(o)).c_str(), counts[o]);
      first = false;
    }
    std::printf("}, \"impact_with_early_contact\": %ld}\n", flagged_early);
  } else {
    std::printf("%zu points (%d x %d) on %d threads in %.3f s\n", points.size(),
                grid.dtheta1_first.n, grid.T_set.n, threads, seconds);
    for (Outcome o : kOutcomes)
      if (counts[o] > 0)
        std::printf("  %-16s %8ld  %5.1f%%\n", std::string(to_string(o)).c_str(), counts[o],
                    100.0 * counts[o] / points.size());
    if (flagged_early > 0)
      std::printf("  (%ld of the impacts landed before T_set)\n", flagged_early);
    if (closest)
      std::printf(
          "smallest |dtheta1^(2) - dtheta1^(1)| = %.3g at dtheta1^(1) = %.6g, T_set = %.6g\n",
          std::abs(closest->difference), closest->dtheta1_first, closest->T_set);
  }
  std::fflush(stdout);
  return 0;
}

}  // namespace wheelgait::cli
