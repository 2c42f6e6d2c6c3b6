//! Signatures of the built-in physics scenes a spec can name with `simulate SCENE { … }`.
//! The language only knows names and arguments; the physics lives in the compiler.

/// One argument of a scene.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SceneArg {
    /// The argument's name.
    pub name: &'static str,
    /// Whether the spec must give it.
    pub required: bool,
    /// What it means (shown in help lines).
    pub doc: &'static str,
}

/// A built-in scene.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct SceneSig {
    /// The scene's name.
    pub name: &'static str,
    /// Its arguments.
    pub args: &'static [SceneArg],
}

const fn arg(name: &'static str, required: bool, doc: &'static str) -> SceneArg {
    SceneArg { name, required, doc }
}

/// Every built-in scene.
pub const SCENES: &[SceneSig] = &[
    SceneSig {
        name: "step_descent",
        args: &[
            arg("height", true, "step height in m (usually the state variable)"),
            arg("flipper", true, "front flipper angle in rad below the horizontal, tip down positive (usually the action)"),
            arg("rear_flipper", false, "rear flipper angle in rad below the horizontal (default 0)"),
            arg("mass", false, "robot mass in kg (default 20)"),
            arg("com_offset", false, "centre-of-mass offset along the body in m, forward positive (default 0)"),
            arg("friction", false, "track-terrain friction coefficient (default 0.8)"),
            arg("torque_limit", false, "flipper motor torque limit in N m (default 25)"),
            arg("speed", false, "commanded track speed in m/s (default 0.4)"),
            arg("duration", false, "episode length in s (default 3; fixed 60 Hz time step)"),
            arg("target_x", false, "target x of the body centre, m past the step edge (default 0.6; the robot starts at -0.6)"),
            arg("tolerance", false, "allowed final position error in m (default 0.2)"),
            arg("flip_limit", false, "pitch beyond which the robot counts as flipped, rad (default 0.9; the scene is 2-D, no roll)"),
        ],
    },
    SceneSig {
        name: "traverse",
        args: &[
            arg("config", true, "flipper configuration index 0-4: I, V, L, U-soft, U-hard (the action)"),
            arg("course", false, "0 the whole course; 1-5 only the step up, step down, pallet, logs or ramp (default 0)"),
            arg("obstacle_scale", false, "multiplies every obstacle height (default 1)"),
            arg("step_up", false, "step-up height in m (default 0.2)"),
            arg("step_down", false, "step-down height in m (default 0.3)"),
            arg("pallet", false, "pallet height in m (default 0.14)"),
            arg("log", false, "log diameter in m; two logs 0.8 m apart (default 0.16)"),
            arg("ramp", false, "ramp height in m; it rises over 1 m and ends in a drop (default 0.25)"),
            arg("mass", false, "robot mass in kg (default 20)"),
            arg("com_offset", false, "centre-of-mass offset along the body in m, forward positive (default 0)"),
            arg("friction", false, "track-terrain friction coefficient (default 0.8)"),
            arg("speed", false, "operator (track) speed in m/s (default 0.4)"),
            arg("period", false, "control period in s (default 0.5)"),
            arg("flip_limit", false, "pitch beyond which the robot counts as flipped, rad (default 1.2)"),
            arg("backup", false, "configuration a shield falls back to when no candidate is safe (default 3)"),
            arg(
                "shield_horizon",
                false,
                "periods of the plan a shield verifies per candidate: the candidate, then at most one switch (default 3)",
            ),
            arg("q_alpha", false, "Q-learning step size, split over the active tiles (default 0.1)"),
            arg("q_epsilon", false, "Q-learning exploration rate, epsilon-greedy (default 0.15)"),
            arg("q_gamma", false, "Q-learning discount per control period (default 0.9)"),
            arg("mode_damping", false, "a configuration change must beat staying by this much Q (default 0)"),
        ],
    },
];

/// Look a scene up by name.
pub fn scene(name: &str) -> Option<&'static SceneSig> {
    SCENES.iter().find(|s| s.name == name)
}
