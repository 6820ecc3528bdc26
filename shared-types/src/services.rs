//! Every service name of the stack, in one place. Isolation between stacks comes from the
//! iceoryx2 resource prefix (see `runtime`), so the names themselves are fixed.

/// Camera frames: `[u8]` payload with a [`crate::FrameHeader`] user header.
pub const CAMERA_FRAME: &str = "soccer/camera/frame";
/// Ground truth per camera frame. Evaluation only: the control path must never open it.
pub const GROUND_TRUTH: &str = "soccer/sim/ground_truth";
/// Referee game state.
pub const GAME_STATE: &str = "soccer/referee/game_state";
/// Simulator and firmware telemetry.
pub const SIM_TELEMETRY: &str = "soccer/sim/telemetry";
/// Vision detections.
pub const DETECTIONS: &str = "soccer/vision/detections";
/// Strategy team commands.
pub const TEAM_COMMAND: &str = "soccer/strategy/team_command";
/// Control status.
pub const CONTROL_STATUS: &str = "soccer/control/status";
/// Fault injection into the world (request-response, injector → field-sim).
pub const SIM_FAULTS: &str = "soccer/sim/faults";
/// Emergency stop requests (anyone → control, which latches them).
pub const ESTOP: &str = "soccer/control/estop";

/// Name of robot `id`'s command service (control → srp-tx).
pub fn robot_command(id: u8) -> String {
    format!("soccer/robot/{id}/command")
}

/// Name of robot `id`'s link status service (srp-tx → control).
pub fn link_status(id: u8) -> String {
    format!("soccer/robot/{id}/link")
}

/// Name of the stage `name`'s input stamps (`soccer/control/inputs`): a
/// [`crate::StageInputs`] after each wake-up that handled an input or a tick or took a side input.
pub fn stage_inputs(name: &str) -> String {
    format!("soccer/{name}/inputs")
}

/// Name of the liveness service of the process `name` (`srp-tx-2`): its [`crate::Progress`]
/// reports, to the supervisor.
pub fn progress(name: &str) -> String {
    format!("soccer/proc/{name}/progress")
}

/// The root of the observers' relay: `soccer run` republishes the state services an
/// observer reads (`soccer top`, the Python examples) under it, so that observers never
/// connect to a service process's ports. See [`observe`].
pub const OBSERVE_ROOT: &str = "soccer/observe/";

/// The relay's copy of the service `name`, carrying the same payload:
/// `soccer/referee/game_state` → `soccer/observe/referee/game_state`,
/// `soccer/robot/2/link` → `soccer/observe/robot/2/link` (the name without its leading
/// `soccer/`, under [`OBSERVE_ROOT`]).
pub fn observe(name: &str) -> String {
    let rest = name.strip_prefix("soccer/").unwrap_or(name);
    format!("{OBSERVE_ROOT}{rest}")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_relay_names_are_the_original_ones_under_soccer_observe() {
        assert_eq!(
            observe(GAME_STATE),
            "soccer/observe/referee/game_state".to_string()
        );
        assert_eq!(observe(DETECTIONS), "soccer/observe/vision/detections");
        assert_eq!(observe(CONTROL_STATUS), "soccer/observe/control/status");
        assert_eq!(observe(SIM_TELEMETRY), "soccer/observe/sim/telemetry");
        assert_eq!(observe(&link_status(3)), "soccer/observe/robot/3/link");
    }
}
