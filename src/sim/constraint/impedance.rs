//! MuJoCo's soft-constraint parameters (powers by `libm`, the same bits on
//! every machine): how `solref` and `solimp` turn a
//! row's violation and velocity into its reference acceleration `aref` and
//! its regulariser `R` (the Computation chapter of MuJoCo's documentation,
//! checked against MuJoCo 4.0.1 to rounding).
//!
//! For a row with violation `r = pos − margin` and velocity `J v`:
//!
//! ```text
//! d    = impedance(|r|)                    solimp: d0 → dmax over width
//! τ    = max(timeconst, 2·timestep)        solref, the safety clamp
//! k    = 1 / (dmax² τ² ζ²),  b = 2 / (dmax τ)
//! aref = −b (J v) − k d r
//! R    = (1 − d)/d · Â                     Â: the row's approximate inverse weight
//! ```

/// MuJoCo's floor on denominators and on `R` (`mjMINVAL`).
const MIN_VALUE: f64 = 1e-15;
/// MuJoCo's bounds on an impedance (`mjMINIMP`, `mjMAXIMP`).
const MIN_IMPEDANCE: f64 = 1e-4;
const MAX_IMPEDANCE: f64 = 0.9999;

/// `solref`'s standard form: a time constant (s) and a damping ratio.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolRef {
    pub timeconst: f64,
    pub dampratio: f64,
}

/// `solimp`: the impedance rises from `d0` at no violation to `dmax` at
/// `width`, along a curve of `power` with its inflection at `midpoint`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SolImp {
    pub d0: f64,
    pub dmax: f64,
    pub width: f64,
    pub midpoint: f64,
    pub power: f64,
}

impl SolRef {
    /// MuJoCo's default, for contacts and joint limits alike.
    pub const DEFAULT: SolRef = SolRef {
        timeconst: 0.02,
        dampratio: 1.0,
    };
}

impl SolImp {
    /// MuJoCo's default (joint limits, and geoms that set none).
    pub const DEFAULT: SolImp = SolImp {
        d0: 0.9,
        dmax: 0.95,
        width: 0.001,
        midpoint: 0.5,
        power: 2.0,
    };

    /// The first three values as a model file gives them, with MuJoCo's
    /// default midpoint and power.
    pub fn from_three([d0, dmax, width]: [f64; 3]) -> SolImp {
        SolImp {
            d0,
            dmax,
            width,
            ..SolImp::DEFAULT
        }
    }

    /// The values clamped as MuJoCo clamps them.
    fn clamped(&self) -> SolImp {
        SolImp {
            d0: self.d0.clamp(MIN_IMPEDANCE, MAX_IMPEDANCE),
            dmax: self.dmax.clamp(MIN_IMPEDANCE, MAX_IMPEDANCE),
            width: self.width.max(0.0),
            midpoint: self.midpoint.clamp(MIN_IMPEDANCE, MAX_IMPEDANCE),
            power: self.power.max(1.0),
        }
    }

    /// The impedance at violation `r` (its sign does not matter).
    pub fn impedance(&self, r: f64) -> f64 {
        let s = self.clamped();
        if s.d0 == s.dmax || s.width <= MIN_VALUE {
            return 0.5 * (s.d0 + s.dmax);
        }
        let x = r.abs() / s.width;
        if x >= 1.0 {
            return s.dmax;
        }
        if x <= 0.0 {
            return s.d0;
        }
        let y = if s.power == 1.0 {
            x
        } else if x <= s.midpoint {
            libm::pow(x, s.power) / libm::pow(s.midpoint, s.power - 1.0)
        } else {
            1.0 - libm::pow(1.0 - x, s.power) / libm::pow(1.0 - s.midpoint, s.power - 1.0)
        };
        s.d0 + y * (s.dmax - s.d0)
    }
}

/// A row's reference-acceleration gains and impedance.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Gains {
    /// Position stiffness `k` (1/s²) and velocity damping `b` (1/s).
    pub k: f64,
    pub b: f64,
    /// Impedance `d` in (0, 1).
    pub d: f64,
}

impl Gains {
    /// The gains of a row with violation `r`, stepped at `timestep`.
    pub fn new(solref: SolRef, solimp: SolImp, r: f64, timestep: f64) -> Gains {
        let dmax = solimp.clamped().dmax;
        let tau = solref.timeconst.max(2.0 * timestep);
        let zeta = solref.dampratio;
        Gains {
            k: 1.0 / (dmax * dmax * tau * tau * zeta * zeta).max(MIN_VALUE),
            b: 2.0 / (dmax * tau).max(MIN_VALUE),
            d: solimp.impedance(r),
        }
    }

    /// `aref` for a row at violation `r` moving at `velocity` (`J v`).
    pub fn reference_acceleration(&self, r: f64, velocity: f64) -> f64 {
        -self.b * velocity - self.k * self.d * r
    }

    /// The regulariser `R` from the row's approximate inverse weight.
    pub fn regulariser(&self, inverse_weight: f64) -> f64 {
        ((1.0 - self.d) / self.d * inverse_weight).max(MIN_VALUE)
    }
}

/// The regulariser of every edge of a pyramidal contact with friction `mu`
/// between bodies of summed translational inverse weight `tran`: MuJoCo
/// takes the first edge's approximate weight `tran (1 + μ²)` and scales it by
/// `2 μ²` (with `impratio` 1), the same for all edges.
pub fn pyramid_regulariser(gains: &Gains, mu: f64, tran: f64) -> f64 {
    let r0 = gains.regulariser(tran * (1.0 + mu * mu));
    2.0 * mu * mu * r0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_ants_contact_and_limit_numbers_match_mujocos() {
        // Figures read off MuJoCo 4.0.1 (efc_KBIP, efc_R) for the Ant at
        // timestep 0.02: solref's 0.02 is clamped to 0.04.
        let contact = Gains::new(
            SolRef::DEFAULT,
            SolImp::from_three([0.8, 0.8, 0.01]),
            -0.01,
            0.02,
        );
        assert!((contact.k - 976.5625).abs() < 1e-9, "{contact:?}");
        assert!((contact.b - 62.5).abs() < 1e-12);
        assert_eq!(contact.d, 0.8);
        // R = tran for μ = 1 and d = 0.8: a lower leg's tran 3.98441.
        let r = pyramid_regulariser(&contact, 1.0, 3.98441);
        assert!((r - 3.98441).abs() < 1e-12, "{r}");

        let limit = Gains::new(SolRef::DEFAULT, SolImp::DEFAULT, -0.01, 0.02);
        assert!((limit.k - 692.520775623).abs() < 1e-6, "{limit:?}");
        assert!((limit.b - 52.6315789474).abs() < 1e-9);
        assert_eq!(limit.d, 0.95);
        let r = limit.regulariser(0.982636);
        assert!((r - 0.0517177).abs() < 1e-7, "{r}");
    }

    #[test]
    fn the_impedance_rises_along_its_curve() {
        let s = SolImp::DEFAULT;
        assert_eq!(s.impedance(0.0), 0.9);
        assert_eq!(s.impedance(0.002), 0.95);
        // At the midpoint, half way; below it, x² / m.
        assert!((s.impedance(0.0005) - 0.925).abs() < 1e-12);
        assert!((s.impedance(-0.00025) - (0.9 + 0.05 * 0.125)).abs() < 1e-12);
        assert!((s.impedance(0.00075) - (0.9 + 0.05 * 0.875)).abs() < 1e-12);
    }
}
