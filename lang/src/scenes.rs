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
            arg("config", true, "flipper configuration index (the action)"),
            arg("course", false, "terrain course index"),
            arg("obstacle_scale", false, "scale of obstacle heights"),
            arg("mass", false, "robot mass in kg"),
            arg("com_offset", false, "centre-of-mass offset in m"),
            arg("friction", false, "track-terrain friction coefficient"),
            arg("speed", false, "operator speed in m/s"),
            arg("period", false, "control period in s"),
        ],
    },
];

/// Look a scene up by name.
pub fn scene(name: &str) -> Option<&'static SceneSig> {
    SCENES.iter().find(|s| s.name == name)
}
