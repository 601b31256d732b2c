//! `RUN/provenance.toml`: which build's bits a run was trained on.
//!
//! ```toml
//! shes_version = "0.1.0"
//! created = "2026-12-16T07:40:12Z"
//! bits_fingerprint = "3f0c2b1a9d8e7f60"   # the bits it trains on now
//! solver = "mujoco"                         # its contact model (absent: "rapier")
//!
//! [[bits_switch]]                # one per `train --accept-new-bits`
//! generation = 120               # generations after it: the new bits
//! from = "3f0c2b1a9d8e7f60"
//! to = "a1b2c3d4e5f60718"
//! at = "2026-12-18T09:02:44Z"
//! shes_version = "0.1.0"
//! ```
//!
//! A run made before runs recorded their bits gets the file when it is
//! first resumed, with `unfingerprinted_until_generation`: the generations
//! up to it were trained on bits nobody recorded.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};

use crate::hash::Fingerprint;
use crate::sim::physics::Solver;

pub const FILE: &str = "provenance.toml";

/// The file's contents.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// The shes version that created the run (or first recorded it).
    pub shes_version: String,
    /// When (UTC).
    pub created: String,
    /// The bits the run trains on now.
    pub bits_fingerprint: Fingerprint,
    /// The physics' contact and limit model (runs from before it was
    /// recorded were all on Rapier's).
    #[serde(default = "before_the_key")]
    pub solver: Solver,
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub unfingerprinted_until_generation: Option<u64>,
    #[serde(default, rename = "bits_switch", skip_serializing_if = "Vec::is_empty")]
    pub switches: Vec<BitsSwitch>,
}

/// The solver of a record that names none: every run was on Rapier's then.
fn before_the_key() -> Solver {
    Solver::Rapier
}

/// A resume on other bits, accepted.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct BitsSwitch {
    /// The last generation trained on `from`.
    pub generation: u64,
    pub from: Fingerprint,
    pub to: Fingerprint,
    /// When (UTC), and by which version.
    pub at: String,
    pub shes_version: String,
}

impl Provenance {
    /// A run's record, started now on `bits` of `solver`'s physics.
    pub fn new(bits: Fingerprint, solver: Solver) -> Provenance {
        Provenance {
            shes_version: env!("CARGO_PKG_VERSION").to_string(),
            created: super::utc_now(),
            bits_fingerprint: bits,
            solver,
            unfingerprinted_until_generation: None,
            switches: Vec::new(),
        }
    }

    pub fn path(run: &Path) -> PathBuf {
        run.join(FILE)
    }

    /// The run's record, `None` if it has none (a run made before runs
    /// recorded one); an error names the file and the key.
    pub fn read(run: &Path) -> Result<Option<Provenance>> {
        let path = Provenance::path(run);
        if !path.exists() {
            return Ok(None);
        }
        let text = crate::fsutil::read_text(&path)?;
        toml::from_str(&text)
            .map(Some)
            .with_context(|| format!("{}: not a valid provenance file", path.display()))
    }

    pub fn write(&self, run: &Path) -> Result<()> {
        let path = Provenance::path(run);
        let text = toml::to_string(self).context("provenance: cannot serialise")?;
        crate::fsutil::write_atomically(&path, text.as_bytes())
            .with_context(|| format!("cannot write {}", path.display()))
    }

    /// Records a switch from the current bits to `to` after generation
    /// `generation`.
    pub fn switch(&mut self, generation: u64, to: Fingerprint) -> BitsSwitch {
        let switch = BitsSwitch {
            generation,
            from: self.bits_fingerprint,
            to,
            at: super::utc_now(),
            shes_version: env!("CARGO_PKG_VERSION").to_string(),
        };
        self.switches.push(switch.clone());
        self.bits_fingerprint = to;
        switch
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_back_what_it_writes_and_names_a_bad_key() {
        let dir = std::env::temp_dir().join(format!("shes-provenance-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut p = Provenance::new(Fingerprint(1), Solver::Mujoco);
        p.switch(7, Fingerprint(2));
        assert_eq!((p.switches.len(), p.switches[0].from), (1, Fingerprint(1)));
        assert_eq!(p.bits_fingerprint, Fingerprint(2));
        p.write(&dir).unwrap();
        assert_eq!(Provenance::read(&dir).unwrap(), Some(p));
        let text = std::fs::read_to_string(Provenance::path(&dir)).unwrap();
        assert!(
            text.contains("bits_fingerprint = \"0000000000000002\""),
            "{text}"
        );
        assert!(text.contains("[[bits_switch]]"), "{text}");
        assert!(text.contains("solver = \"mujoco\""), "{text}");
        // A record from before the solver was recorded is Rapier's.
        let old = text.replace("solver = \"mujoco\"\n", "");
        std::fs::write(Provenance::path(&dir), old).unwrap();
        let read = Provenance::read(&dir).unwrap().unwrap();
        assert_eq!(read.solver, Solver::Rapier);

        std::fs::write(Provenance::path(&dir), "bits_fingerprint = \"xyz\"").unwrap();
        let e = format!("{:#}", Provenance::read(&dir).unwrap_err());
        assert!(
            e.contains("provenance.toml") && e.contains("16 hex digits"),
            "{e}"
        );
        std::fs::write(Provenance::path(&dir), text.replace("created", "createdd")).unwrap();
        let e = format!("{:#}", Provenance::read(&dir).unwrap_err());
        assert!(e.contains("createdd"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
