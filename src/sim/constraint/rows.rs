//! The constraint rows of one physics step: joint limits past their range
//! and the four edges of every contact's pyramidal friction cone, each with
//! its Jacobian, reference acceleration and stiffness `D = 1/R`.
//!
//! A contact with friction μ, normal `n` and tangents `t₁`, `t₂` gives the
//! edges `n + μt₁`, `n − μt₁`, `n + μt₂`, `n − μt₂` (as rows of the contact
//! point's Jacobian); each edge's force is ≥ 0, their sum the normal force.
//! A limit row is `+e` past the lower bound, `−e` past the upper one.

use nalgebra::Vector3;

use super::contacts::Contact;
use super::impedance::{Gains, SolImp, SolRef, pyramid_regulariser};

/// The rows, flat: `jacobian` is `len × nv`, row-major.
#[derive(Default)]
pub struct Rows {
    pub nv: usize,
    pub jacobian: Vec<f64>,
    pub aref: Vec<f64>,
    pub stiffness: Vec<f64>,
    /// Reused for each contact's 3 × nv point Jacobian.
    point: Vec<f64>,
}

/// Soft-constraint parameters of one kind of row.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Softness {
    pub solref: SolRef,
    pub solimp: SolImp,
}

impl Rows {
    pub fn clear(&mut self, nv: usize) {
        self.nv = nv;
        self.jacobian.clear();
        self.aref.clear();
        self.stiffness.clear();
    }

    pub fn len(&self) -> usize {
        self.aref.len()
    }

    pub fn is_empty(&self) -> bool {
        self.aref.is_empty()
    }

    fn push(&mut self, softness: &Gains, r: f64, velocity: &[f64], stiffness: f64) {
        let start = self.jacobian.len() - self.nv;
        let row = &self.jacobian[start..];
        let jv: f64 = row.iter().zip(velocity).map(|(j, v)| j * v).sum();
        self.aref.push(softness.reference_acceleration(r, jv));
        self.stiffness.push(stiffness);
    }

    /// A limit row on DoF `dof` when `distance` (to the bound, negative
    /// past it) is below 0: `sign` +1 for the lower bound, −1 for the upper.
    #[allow(clippy::too_many_arguments)]
    pub fn push_limit(
        &mut self,
        softness: &Softness,
        timestep: f64,
        dof: usize,
        sign: f64,
        distance: f64,
        inverse_weight: f64,
        velocity: &[f64],
    ) {
        if distance >= 0.0 {
            return;
        }
        let gains = Gains::new(softness.solref, softness.solimp, distance, timestep);
        let start = self.jacobian.len();
        self.jacobian.resize(start + self.nv, 0.0);
        self.jacobian[start + dof] = sign;
        self.push(
            &gains,
            distance,
            velocity,
            1.0 / gains.regulariser(inverse_weight),
        );
    }

    /// The four pyramid edges of `contact` on a link: `link_jacobian` is the
    /// link's 6 × nv Jacobian (rows: its centre of mass's velocity, then its
    /// angular velocity) and `com` that centre; `sign` is +1 when the normal
    /// points into the robot, −1 when out of it. `margin` is the pair's.
    #[allow(clippy::too_many_arguments)]
    pub fn push_contact(
        &mut self,
        softness: &Softness,
        timestep: f64,
        contact: &Contact,
        margin: f64,
        friction: f64,
        tran: f64,
        link_jacobian: &[f64],
        com: Vector3<f64>,
        sign: f64,
        velocity: &[f64],
    ) {
        let nv = self.nv;
        // The contact point's velocity: v_com + ω × (p − com).
        let arm = contact.pos - com;
        self.point.clear();
        self.point.resize(3 * nv, 0.0);
        for c in 0..nv {
            let lin = &link_jacobian[c * 6..c * 6 + 3];
            let w = Vector3::new(
                link_jacobian[c * 6 + 3],
                link_jacobian[c * 6 + 4],
                link_jacobian[c * 6 + 5],
            );
            let v = Vector3::new(lin[0], lin[1], lin[2]) + w.cross(&arm);
            for k in 0..3 {
                self.point[k * nv + c] = v[k];
            }
        }
        let r = contact.dist - margin;
        let gains = Gains::new(softness.solref, softness.solimp, r, timestep);
        let stiffness = 1.0 / pyramid_regulariser(&gains, friction, tran);
        let [n, t1, t2] = contact.frame;
        for (tangent, mu) in [
            (t1, friction),
            (t1, -friction),
            (t2, friction),
            (t2, -friction),
        ] {
            let direction = (n + tangent * mu) * sign;
            let start = self.jacobian.len();
            self.jacobian.resize(start + nv, 0.0);
            for c in 0..nv {
                self.jacobian[start + c] = direction.x * self.point[c]
                    + direction.y * self.point[nv + c]
                    + direction.z * self.point[2 * nv + c];
            }
            self.push(&gains, r, velocity, stiffness);
        }
    }
}
