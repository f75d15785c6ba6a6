// The motion sources of the motion stage besides guiding (which is the
// guidance module's cycle): production playback (stage_playback.cpp) and
// the tool identification (stage_identify.cpp). Private to src/box.
#pragma once
#include "stages.hpp"

namespace wtp {
namespace stage {

/// A motion source's candidate for this cycle: starts as a hold at the references being sent.
struct Candidate {
  Joints q_rad = Joints::Zero();   ///< rad
  Joints dq_rad = Joints::Zero();  ///< rad/s
  bool non_finite = false;         ///< the source's own output check failed
};

// ---- playback (stage_playback.cpp)
/// One playback cycle from the references being sent `cmd`; on a force point
/// the force loop along tool z on the wrench `w` offsets the path's references.
void playback_step(const JointCommand& cmd, const WrenchAtP& w, const CellParams& cell, const MotionParams& p,
                   double dt_s, PlaybackStage& s, Candidate& out);
/// Not in playback this cycle (state st): a plan in progress is cancelled.
void playback_idle(BoxState st, const JointCommand& cmd, PlaybackStage& s);
/// Edges of this cycle: override while playing, the button that started playback.
void playback_buttons(ButtonMask edges, BoxState st, int started_by, PlaybackStage& s);
/// Contact stop: in playback, the wrench at P (before the deadband) above program.contact_force / _torque.
bool playback_contact(const WrenchAtP& w, BoxState prev_state, const MotionParams& p);

// ---- identification (stage_identify.cpp)
/// The identification was entered this cycle, from the references being sent.
void identify_start(const JointCommand& cmd, const WrenchAtP& wrench, const CellParams& cell, const MotionParams& p,
                    IdentifyStage& s);
/// One identification cycle; an outcome goes to `tool` (the writer) and, accepted, to `update`.
void identify_step(const MotionInputs& in, const CellParams& cell, double dt_s, IdentifyStage& s, Candidate& out,
                   ToolUpdate& update, ToolOutbox& tool);
/// Not identifying this cycle: a run in progress is abandoned (nothing applied).
void identify_idle(IdentifyStage& s, ToolOutbox& tool);

}  // namespace stage
}  // namespace wtp
