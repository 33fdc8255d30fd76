// A small command-line option parser and the options every simulation command shares.
#pragma once

#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

#include "wheelgait/stride.h"

namespace wheelgait::cli {

/// A bad command line: printed as one line, exit code 2.
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Long options only: `--name value` or `--name=value`; values may start with '-'.
class OptionParser {
 public:
  OptionParser(std::string command, std::string summary);

  void add_double(const std::string& name, double* target, const std::string& help);
  void add_int(const std::string& name, int* target, const std::string& help);
  void add_string(const std::string& name, std::string* target, const std::string& help);
  void add_flag(const std::string& name, bool* target, const std::string& help);
  /// A comma-separated list of exactly `size` numbers; sets `*given` when present.
  void add_list(const std::string& name, std::vector<double>* target, size_t size, bool* given,
                const std::string& help);

  /// Parses argv[1..argc) (argv[0] is the command). Returns false when --help was printed.
  /// Throws UsageError on unknown options, missing or malformed values.
  bool parse(int argc, char** argv);
  bool given(const std::string& name) const;
  std::string help() const;

 private:
  struct Option {
    std::string name, metavar, help;
    bool takes_value;
    std::function<void(const std::string&)> set;
  };
  std::string command_, summary_;
  std::vector<Option> options_;
  std::vector<std::string> given_;
};

/// Parses a finite double, naming the option on failure.
double parse_double(const std::string& option, const std::string& text);
/// Parses comma-separated finite doubles.
std::vector<double> parse_list(const std::string& option, const std::string& text);

/// The model, controller and integrator options shared by the simulation commands.
struct ModelOptions {
  Parameters params;
  SimulationOptions sim;
  std::string gait = "wheel", controller = "baseline";
  std::string early_contact = "impact", lift_off = "fail";
  double tol = 1e-10;
  bool refine_extremes = false;   ///< --refine-extremes: SimulationOptions::refine_extremes on
  bool sampled_extremes = false;  ///< --sampled-extremes: the default, accepted for old scripts

  /// Registers --phi --alpha --tset --mH --mL --a --b --g --kp --kd --gait --controller
  /// --early-contact --lift-off --tol --mu --t-max --refine-extremes --sampled-extremes.
  void add_to(OptionParser* parser);
  /// Resolves the names and validates everything (throws UsageError with the reason).
  void finish();
};

/// Appends printf's "%<width>.<precision>f" of v to *out, the same characters, through
/// std::to_chars (a tenth of printf's instructions: rollout prints a line a stride).
void append_fixed(std::string* out, double v, int width, int precision);
/// Appends s right-aligned in `width` (printf's "%<width>s"), or left-aligned if `left`.
void append_padded(std::string* out, const std::string& s, int width, bool left = false);

}  // namespace wheelgait::cli
