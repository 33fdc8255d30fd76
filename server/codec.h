// Codec: wire messages (wheelgait.v1) <-> environment and analysis types. The env library knows
// nothing of protobuf; this is the only place the two meet. Decoders validate and throw
// StatusError (INVALID_ARGUMENT) naming the offending field; they change nothing.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "status.h"
#include "wheelgait/analysis.h"
#include "wheelgait/environment.h"
#include "wheelgait/v1/wheelgait.pb.h"
#include "wheelgait/vector_env.h"

namespace wheelgait::server::codec {

/// Unset optional fields keep the value of `base`.
Parameters decode(const v1::Parameters& m, Parameters base = {});
SimulationOptions decode(const v1::SimulationOptions& m, SimulationOptions base);
/// The environment configuration (validated with EnvConfig::validate()).
EnvConfig decode(const v1::EnvConfig& m, v1::ActionMode mode);
ActionMode decode(v1::ActionMode mode);
AutoresetMode decode(v1::AutoresetMode mode);
v1::ActionMode encode(ActionMode mode);
v1::AutoresetMode encode(AutoresetMode mode);
v1::Outcome encode(Outcome outcome);
/// A float64 array spec of shape [size] named `name` ("observation", "action").
void encode(const Spec& spec, const std::string& name, v1::Spec* out);
/// The reward spec: a float64 scalar, unbounded.
void encode_reward_spec(v1::Spec* out);
/// The configuration in force, every field set (randomization ranges only where set).
void encode(const EnvConfig& config, v1::EnvConfig* out);
/// The seeds of a ResetRequest for `n` sub-environments: empty, one (expanded to s + i), or n.
std::vector<std::optional<std::uint64_t>> decode_seeds(const v1::ResetRequest& m, std::size_t n);
/// The tick count of a StepRequest (0 means 1).
int decode_ticks(const v1::StepRequest& m);

/// The info columns of every sub-environment; the doubles only when `full`. With `episodes`,
/// also each sub-environment's episode parameters (Info.episode_parameters).
void encode(const std::vector<StepInfo>& infos, bool full, v1::Info* out,
            const VectorEnvironment* episodes = nullptr);

/// A decoded ResetRequest for a batch of `n` sub-environments.
struct ResetArgs {
  std::vector<std::optional<std::uint64_t>> seeds;
  std::vector<ResetOptions> options;
  std::vector<std::uint8_t> mask;
};
ResetArgs decode(const v1::ResetRequest& m, std::size_t n);

/// Checks a StepRequest's action count against the batch (INVALID_ARGUMENT otherwise).
void check_action_count(const v1::StepRequest& m, std::size_t num_envs, std::size_t action_size);

/// Fills a reset or step reply from the batch's result buffers.
/// `env` (optional) supplies the episode parameters of reset replies and of step replies in which
/// a sub-environment was reset.
void encode_reset(const VectorStepResult& r, bool full_info, v1::ResetResponse* out,
                  const VectorEnvironment* env = nullptr);
void encode_step(const VectorStepResult& r, bool same_step, bool full_info, v1::StepResponse* out,
                 const VectorEnvironment* env = nullptr);
/// encode_step in pieces, for a step cut into slices: begin_step_reply sizes every field of the
/// reply for n sub-environments of `observation_size` values each (the episode parameters when
/// `params`: `env` is then given to encode_step_range); encode_step_range writes sub-environments
/// [begin, end), whose results are final (disjoint ranges may be written concurrently);
/// end_step_reply, once all are written, drops the episode parameters if no sub-environment was
/// reset. The message is encode_step's. Concurrent ranges are safe because begin_step_reply creates
/// every submessage and sizes every array: encode_step_range only reads the message's structure
/// (proto3 submessages have no presence bits to set) and writes its own elements.
void begin_step_reply(std::size_t n, std::size_t observation_size, bool same_step, bool full_info,
                      bool params, v1::StepResponse* out);
void encode_step_range(const VectorStepResult& r, std::size_t begin, std::size_t end,
                       bool same_step, bool full_info, const VectorEnvironment* env,
                       v1::StepResponse* out);
void end_step_reply(const VectorStepResult& r, v1::StepResponse* out);

/// Analysis.
NewtonOptions decode(const v1::NewtonOptions& m);
void encode(const Orbit& orbit, v1::FixedPointResponse* out);
void encode(const Multipliers& multipliers, v1::MultipliersResponse* out);
SweepGrid decode(const v1::SweepRequest& m);
void encode(const std::vector<SweepPoint>& points, v1::SweepResponse* out);

}  // namespace wheelgait::server::codec
