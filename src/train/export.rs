//! Trained policies as a documented JSON file (`shes export`), for use
//! outside shes: `tools/run_exported.py` (numpy only) computes the actions.
//!
//! Schema `shes-policy`, version 1:
//!
//! - `format` ("shes-policy"), `version` (1), `method` ("shes" or "es"),
//!   `scene`, `generation`, `env_steps`, `observation_size`, `action_size`.
//! - `networks`: one object per network (ES: `policy`; SHES: `controller`,
//!   then `primitive`), each with
//!   - `name`; `inputs`: what it reads (`"observation"`, or for the
//!     primitive `"goal(3) + observation[a:b]"`);
//!   - `obs_mean`, `obs_inv_std`, `obs_clip`: its input x is normalised as
//!     clip((x − mean) · inv_std, −clip, clip) first;
//!   - `layers`: in order, each `{ "weights": [[...]], "bias": [...],
//!     "activation": "tanh" }`, `weights[i][j]` from input i to output j,
//!     so a layer is y = tanh(x · W + b);
//!   - `output_scale`: the last layer's output is multiplied by it.
//! - `tanh`: the activation as shes computes it, x·P(x²)/Q(x²) with |x|
//!   clamped to `clamp` (|error| < 4e-7 against tanh): `p`, `q`, `clamp`.
//! - `hierarchy` (SHES only): `controller` ("direct" or "onehot"),
//!   `interval` (env steps between controller steps), `distance` (k),
//!   `encoding` ("angle", "angle_dc" or "vector"), `primitive_obs` [a, b],
//!   `goal_inputs` (3), `direct_floor` (1/√2: each direct coordinate's
//!   least magnitude), `onehot_min_distance` (1 m). What they mean:
//!   `crate::hrl`'s module doc.

use serde_json::{Value, json};

use crate::es::EsState;
use crate::hrl::{ControllerKind, GOAL_INPUTS, GoalEncoding, Hierarchy};
use crate::policy::Mlp;
use crate::policy::tanh::{P, Q};

pub const FORMAT: &str = "shes-policy";
pub const VERSION: u32 = 1;

/// One network's object.
pub fn network(name: &str, mlp: &Mlp, state: &EsState, inputs: &str) -> Value {
    let norm = state.obs.normaliser();
    let mut layers = Vec::new();
    let mut offset = 0;
    for w in mlp.sizes().windows(2) {
        let (n_in, n_out) = (w[0], w[1]);
        let weights: Vec<&[f32]> = state.theta[offset..offset + n_in * n_out]
            .chunks(n_out)
            .collect();
        let bias = &state.theta[offset + n_in * n_out..offset + n_in * n_out + n_out];
        offset += n_in * n_out + n_out;
        layers.push(json!({ "weights": weights, "bias": bias, "activation": "tanh" }));
    }
    json!({
        "name": name,
        "inputs": inputs,
        "obs_mean": norm.mean,
        "obs_inv_std": norm.inv_std,
        "obs_clip": 5.0,
        "layers": layers,
        "output_scale": mlp.output_scale(),
    })
}

/// The hierarchy's constants.
pub fn hierarchy(h: &Hierarchy) -> Value {
    json!({
        "controller": match h.kind {
            ControllerKind::Direct => "direct",
            ControllerKind::Onehot => "onehot",
        },
        "interval": h.interval,
        "distance": h.distance,
        "encoding": match h.encoding {
            GoalEncoding::Angle => "angle",
            GoalEncoding::AngleDc => "angle_dc",
            GoalEncoding::Vector => "vector",
        },
        "primitive_obs": [h.primitive_obs.start, h.primitive_obs.end],
        "goal_inputs": GOAL_INPUTS,
        "direct_floor": std::f64::consts::FRAC_1_SQRT_2,
        "onehot_min_distance": 1.0,
    })
}

/// The file's top level around `networks` (and `hierarchy`).
pub fn document(
    method: &str,
    scene: &str,
    state: &[EsState],
    sizes: (usize, usize),
    networks: Vec<Value>,
    hierarchy: Option<Value>,
) -> Value {
    let mut doc = json!({
        "format": FORMAT,
        "version": VERSION,
        "method": method,
        "scene": scene,
        "generation": state[0].generation,
        "env_steps": state[0].env_steps,
        "observation_size": sizes.0,
        "action_size": sizes.1,
        "networks": networks,
        "tanh": { "p": P, "q": Q, "clamp": 9.0 },
    });
    if let Some(h) = hierarchy {
        doc["hierarchy"] = h;
    }
    doc
}
