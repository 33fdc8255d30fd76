// The versioned state blob of Environment::get_state / set_state, and the configuration hash.
//
// Layout (host byte order, IEEE-754 doubles):
//   magic "WGENVST\0" (8) | version u32 | mode u32 | config hash u64 | payload size u64 |
//   payload | FNV-1a of everything before it u64.
// The payload writes every mutable field, one by one, in the order of serialize below. Of the
// walker's steppers only the active one is written (Walker::Steppers: a stride reads no other;
// 992 bytes for the zero dynamics' Taylor stepper, 1,856 for the full model's, 2,104 for its
// DOP853), with its flags, and only while a stride is under way: a finished walker's steppers are
// never read again (begin_stride starts from fresh ones). The others are restored fresh. A
// stride-mode blob, taken between strides, takes about 900 bytes; a tick-mode one mid-stride
// about 2.0 KB on the zero dynamics (4,096 of either fit a 16 MiB message).
#include <algorithm>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <type_traits>

#include "env_internal.h"

namespace wheelgait {
namespace env_detail {
namespace {

constexpr char kMagic[8] = {'W', 'G', 'E', 'N', 'V', 'S', 'T', '\0'};
// 2: the generator's seeded flag, the episode statistics and the 1.1 info fields.
// 3: the walker's steppers (DOP853, DOPRI5, zero dynamics) and the residual of its last step.
// 4: the steppers only while a stride is under way (a flag byte says whether they follow).
// 5: of the steppers only the active one, after the flags that say which.
// 6: the full model's DOP853 state in output-error coordinates [θ1, e, θ̇1, ė, W] (stride.cc).
// 7: DOP853 steppers carry their PI controller (β and the last error's power; the zero dynamics
//    use it), and the step-ahead flags the time of an impact pending in that step (t_event).
// 8: the zero dynamics on a Taylor stepper over [θ1, θ̇1] (their hip work is the energy's change:
//    the walker's stride-start energy e0); the step-ahead flags carry the Fz window of the
//    advances' ends; an extremum tracker's count is 8 bytes.
// 9: the full model's Taylor stepper over [θ1, e, θ̇1, ė] (the default under the baseline
//    controller; hip work by the energy balance, as on the zero dynamics).
constexpr std::uint32_t kVersion = 9;

// The steppers are plain data (doubles, Eigen fixed-size vectors of doubles, longs) with private
// members: they are copied as bytes (Walker::set_data checks them).
using Steppers = Walker::Steppers;
static_assert(sizeof(Walker::StepperFlags) % sizeof(double) == 0 &&
                  sizeof(TaylorStepper<2>) % sizeof(double) == 0 &&
                  sizeof(TaylorStepper<4>) % sizeof(double) == 0 &&
                  sizeof(Dop853<5>) % sizeof(double) == 0 &&
                  sizeof(DormandPrince5<5>) % sizeof(double) == 0,
              "a stepper has tail padding");
static_assert(sizeof(long) == sizeof(double), "the blob assumes a 64-bit long");

class Writer {
 public:
  template <class T>
  void pod(const T& v) {
    static_assert(std::is_arithmetic_v<T> || std::is_enum_v<T>);
    raw(&v, sizeof v);
  }
  void raw(const void* p, std::size_t n) { out_.append(static_cast<const char*>(p), n); }
  void b(bool v) { pod<std::uint8_t>(v ? 1 : 0); }
  template <int N>
  void vec(const Eigen::Matrix<double, N, 1>& v) {
    for (int i = 0; i < N; ++i) pod(v[i]);
  }
  std::string& str() { return out_; }

 private:
  std::string out_;
};

class Reader {
 public:
  Reader(const char* p, std::size_t n) : p_(p), end_(p + n) {}
  template <class T>
  void pod(T* v) {
    raw(v, sizeof *v);
  }
  void raw(void* dst, std::size_t n) {
    if (static_cast<std::size_t>(end_ - p_) < n)
      throw std::invalid_argument("invalid environment state: truncated blob");
    std::memcpy(dst, p_, n);
    p_ += n;
  }
  void b(bool* v) {
    std::uint8_t x;
    pod(&x);
    if (x > 1) throw std::invalid_argument("invalid environment state: bad flag byte");
    *v = x == 1;
  }
  template <int N>
  void vec(Eigen::Matrix<double, N, 1>* v) {
    for (int i = 0; i < N; ++i) pod(&(*v)[i]);
  }
  bool done() const { return p_ == end_; }

 private:
  const char* p_;
  const char* end_;
};

// One function for both directions: `io` is a Writer over const data or a Reader over mutable.
struct Out {
  Writer* w;
  template <class T>
  void operator()(const T& v) {
    if constexpr (std::is_same_v<T, bool>) {
      w->b(v);
    } else if constexpr (std::is_arithmetic_v<T> || std::is_enum_v<T>) {
      w->pod(v);
    } else {
      w->vec(v);
    }
  }
};
struct In {
  Reader* r;
  template <class T>
  void operator()(T& v) {
    if constexpr (std::is_same_v<T, bool>) {
      r->b(&v);
    } else if constexpr (std::is_arithmetic_v<T> || std::is_enum_v<T>) {
      r->pod(&v);
    } else {
      r->vec(&v);
    }
  }
};

template <class IO, class P>
void io_parameters(IO& io, P& p) {
  io(p.m_H), io(p.m_L), io(p.a), io(p.b), io(p.g), io(p.phi), io(p.k_p), io(p.k_d);
  io(p.alpha), io(p.T_set), io(p.gait), io(p.controller);
}

template <class IO, class E>
void io_extremum(IO& io, E& x) {
  io(x.t[0]), io(x.t[1]), io(x.f[0]), io(x.f[1]), io(x.n);
}

template <class IO, class R>
void io_result(IO& io, R& r) {
  io(r.outcome), io(r.end), io(r.post);
  io(r.impact.post), io(r.impact.step_length), io(r.impact.dq_plus), io(r.impact.impulse);
  io(r.impact.rear_tip_dz), io(r.impact.rear_leg_takes_off);
  auto& g = r.diagnostics;
  io(g.period), io(g.fz_min), io(g.fz_max), io(g.t_fz_min), io(g.u_max), io(g.fx_fz_max);
  io(g.hip_work), io(g.step_length), io(g.early_contact), io(g.rhs_evaluations), io(g.steps);
}

template <class IO, class I>
void io_info(IO& io, I& i) {
  io(i.outcome), io(i.stride_ended), io(i.early_contact), io(i.out_of_bounds), io(i.strides);
  io(i.stride_time);
  for (auto& v : i.post_impact) io(v);
  io(i.fz_min), io(i.hip_work), io(i.distance), io(i.time);
  io(i.terminated), io(i.truncated);
  io(i.reset), io(i.stride_end_time), io(i.u), io(i.fx), io(i.fz), io(i.ticks);
  io(i.episode_return), io(i.episode_length), io(i.episode_time);
}

// The episode fields other than the walker's data and parameters.
template <class IO, class D>
void io_episode(IO& io, D& d) {
  for (auto& w : d.rng.s) io(w);
  io(d.seeded), io(d.episode_return), io(d.episode_length);
  io(d.has_episode), io(d.running), io(d.post), io(d.stance_x), io(d.hip_x0), io(d.hip_x);
  io(d.ticks), io(d.time);
  for (auto& v : d.obs) io(v);
  io_info(io, d.info);
}

template <class IO, class T>
void io_walker_data(IO& io, T& w) {
  // The trajectory through its coefficients; the stepper as bytes (above).
  io(w.stance_x), io(w.e0), io(w.residual), io(w.last_residual), io(w.prev_residual);
  io(w.armed), io(w.finished), io(w.sampled_start), io(w.next_record);
  io_extremum(io, w.fz), io_extremum(io, w.u), io_extremum(io, w.ratio);
  io_result(io, w.result);
}

template <class T>
void check_enum(T v, int count, const char* name) {
  const int i = static_cast<int>(v);
  if (i < 0 || i >= count)
    throw std::invalid_argument(std::string("invalid environment state: bad ") + name + " " +
                                std::to_string(i));
}

// Cheap field-by-field checks that a restored episode is one the simulator could have reached
// (a blob with a recomputed checksum must not step into garbage).
void check_reachable(const EnvData& d, const Parameters& p, const Walker::Data& wd) {
  auto fail = [](const std::string& what) {
    throw std::invalid_argument("invalid environment state: " + what);
  };
  const EnvConfig& c = d.config;
  const DomainRandomization& r = c.randomization;
  auto same_or_in = [&](const char* name, double v, double configured,
                        const std::optional<Range>& range) {
    if (range ? !(v >= range->low && v <= range->high) : v != configured)
      fail(std::string("parameter ") + name + " is neither the configured one nor in its range");
  };
  same_or_in("m_H", p.m_H, c.params.m_H, r.m_H);
  same_or_in("m_L", p.m_L, c.params.m_L, r.m_L);
  same_or_in("a", p.a, c.params.a, r.a);
  same_or_in("b", p.b, c.params.b, r.b);
  same_or_in("phi", p.phi, c.params.phi, r.phi);
  if (p.g != c.params.g || p.k_p != c.params.k_p || p.k_d != c.params.k_d ||
      p.gait != c.params.gait || p.controller != c.params.controller)
    fail("g, gains, gait or controller differ from the configuration");
  if (!(d.time >= 0 && d.time < 1e9) || d.ticks < 0 || d.info.strides < 0)
    fail("negative or non-finite episode time or counters");
  if (!d.post.allFinite() || !std::isfinite(d.stance_x) || !std::isfinite(d.hip_x) ||
      !std::isfinite(d.hip_x0))
    fail("non-finite state");
  if (d.running) {
    // A running episode's observation is inside the declared bounds (else it had ended), and so,
    // within a factor of 2, is the integrator's state.
    if (!d.observation_spec.contains(d.obs.data())) fail("a running episode out of bounds");
    auto check = [&](double y, int k) {
      const double bound =
          2 * std::max(std::abs(d.observation_spec.low[k]), std::abs(d.observation_spec.high[k]));
      if (!(std::abs(y) <= bound)) fail("the integrator state is out of bounds");
    };
    const Walker::Steppers& st = wd.steppers;
    if (st.on_zero) {  // the zero dynamics integrate [θ1, θ̇1]
      check(st.zero.y()[0], 0);
      check(st.zero.y()[1], 2);
    } else {
      // DOP853's and the Taylor stepper's state is [θ1, e, θ̇1, ė, (W)] (e = θ1 - θ2 - y_d, tiny
      // on any reachable state): e and ė are held to θ2's and θ̇2's bounds, which no reachable
      // state comes near.
      const StepperKind kind = d.walker.full_stepper();
      for (int k = 0; k < 4; ++k)
        check(kind == StepperKind::kTaylor   ? st.series.y()[k]
              : kind == StepperKind::kDop853 ? st.full.y()[k]
                                             : st.dopri5.y()[k],
              k);
    }
  }
}

}  // namespace

std::string serialize(const EnvData& d) {
  Writer w;
  w.raw(kMagic, sizeof kMagic);
  w.pod(kVersion);
  w.pod(static_cast<std::uint32_t>(d.config.mode));
  w.pod(d.config_hash);
  const std::size_t size_at = w.str().size();
  w.pod(std::uint64_t{0});
  const std::size_t payload_at = w.str().size();
  Out out{&w};
  io_parameters(out, d.params);
  io_episode(out, d);
  const Walker::Data& wd = d.walker.data();
  const bool steppers = !wd.finished;
  out(steppers);
  if (steppers) {
    w.raw(static_cast<const Walker::StepperFlags*>(&wd.steppers), sizeof(Walker::StepperFlags));
    const auto a = Walker::active_stepper(wd.steppers, d.walker.full_stepper());
    w.raw(a.first, a.second);
  }
  const auto& a = wd.trajectory.coefficients();
  for (double c : a) out(c);
  out(wd.trajectory.y_set()), out(wd.trajectory.T_set());
  io_walker_data(out, wd);
  const std::uint64_t payload = w.str().size() - payload_at;
  std::memcpy(&w.str()[size_at], &payload, sizeof payload);
  const std::uint64_t sum = fnv1a(w.str().data(), w.str().size());
  w.pod(sum);
  return std::move(w.str());
}

void deserialize(std::string_view blob, EnvData* d) {
  constexpr std::size_t kHeader = sizeof kMagic + 4 + 4 + 8 + 8;
  if (blob.size() < kHeader + 8)
    throw std::invalid_argument("invalid environment state: blob of " +
                                std::to_string(blob.size()) + " bytes is too short");
  if (std::memcmp(blob.data(), kMagic, sizeof kMagic) != 0)
    throw std::invalid_argument("invalid environment state: not a wheelgait environment blob");
  std::uint64_t sum;
  std::memcpy(&sum, blob.data() + blob.size() - 8, 8);
  if (sum != fnv1a(blob.data(), blob.size() - 8))
    throw std::invalid_argument("invalid environment state: checksum mismatch (corrupt blob)");
  Reader r(blob.data() + sizeof kMagic, blob.size() - sizeof kMagic - 8);
  std::uint32_t version, mode;
  std::uint64_t hash, payload;
  r.pod(&version);
  if (version != kVersion)
    throw std::invalid_argument("invalid environment state: version " + std::to_string(version) +
                                ", expected " + std::to_string(kVersion));
  r.pod(&mode);
  r.pod(&hash);
  if (mode != static_cast<std::uint32_t>(d->config.mode) || hash != d->config_hash)
    throw std::invalid_argument(
        "invalid environment state: the blob is from an environment with another configuration");
  r.pod(&payload);
  if (payload != blob.size() - kHeader - 8)
    throw std::invalid_argument("invalid environment state: payload size mismatch");
  In in{&r};
  Parameters p;
  io_parameters(in, p);
  check_enum(p.gait, 2, "gait");
  check_enum(p.controller, 2, "controller");
  p.validate();
  io_episode(in, *d);
  check_enum(d->info.outcome, 9, "outcome");
  Walker::Data wd;
  bool steppers = false;
  in(steppers);
  wd.steppers = Walker::fresh_steppers(d->walker.options());
  if (steppers) {
    r.raw(static_cast<Walker::StepperFlags*>(&wd.steppers), sizeof(Walker::StepperFlags));
    if (wd.steppers.on_zero != 0 && wd.steppers.on_zero != 1)
      throw std::invalid_argument("invalid environment state: bad path flag");
    const auto a = Walker::active_stepper(wd.steppers, d->walker.full_stepper());
    r.raw(a.first, a.second);
  }
  std::array<double, 6> a;
  double y_set, T_set;
  for (double& c : a) in(c);
  in(y_set), in(T_set);
  wd.trajectory = DesiredTrajectory::from_coefficients(a, y_set, T_set);
  io_walker_data(in, wd);
  check_enum(wd.result.outcome, 9, "stride outcome");
  if (!r.done()) throw std::invalid_argument("invalid environment state: trailing bytes");
  if (steppers == wd.finished)
    throw std::invalid_argument(std::string("invalid environment state: ") +
                                (steppers ? "a finished walker with integrator state"
                                          : "a stride under way without integrator state"));
  if (d->running && d->config.mode == ActionMode::kTick && wd.finished)
    throw std::invalid_argument("invalid environment state: a running tick episode has no stride");
  if (d->running && !d->has_episode)
    throw std::invalid_argument("invalid environment state: running without an episode");
  check_reachable(*d, p, wd);
  d->walker = Walker(Model(p), d->config.sim);
  d->walker.set_data(wd);
  d->params = p;
}

std::uint64_t hash_config(const EnvConfig& c) {
  Writer w;
  Out out{&w};
  io_parameters(out, c.params);
  const SimulationOptions& s = c.sim;
  out(s.rtol), out(s.atol), out(s.h_max), out(s.t_max), out(s.early_contact), out(s.lift_off);
  out(s.mu), out(s.record_interval), out(s.max_steps), out(s.path), out(s.stepper);
  out(c.mode), out(c.stride_action_alpha), out(c.T_set_bounds.low), out(c.T_set_bounds.high);
  out(c.alpha_bounds.low), out(c.alpha_bounds.high), out(c.dt), out(c.u_max);
  out(c.dtheta_minus), out(c.start_noise.dtheta_minus), out(c.start_noise.dtheta);
  out(c.max_strides), out(c.max_seconds), out(c.max_rate);
  const RewardWeights& rw = c.reward;
  out(rw.survival), out(rw.velocity_change), out(rw.progress), out(rw.torque), out(rw.stride);
  out(rw.failure);
  for (const std::optional<Range>* r :
       {&c.randomization.phi, &c.randomization.m_H, &c.randomization.m_L, &c.randomization.a,
        &c.randomization.b}) {
    out(r->has_value());
    if (*r) out((*r)->low), out((*r)->high);
  }
  return fnv1a(w.str().data(), w.str().size());
}

}  // namespace env_detail
}  // namespace wheelgait
