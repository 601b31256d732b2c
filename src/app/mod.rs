//! The application: the `shes` command and what only it uses.
//!
//! - [`cli`]: the command line, one validated configuration per verb;
//! - [`bench`]: throughput measurements (`shes bench`);
//! - [`episode`]: one episode recorded (path, goals, objects, link poses);
//! - [`render`]: top-down SVG pictures of episodes;
//! - [`replay`]: 3D replays of episodes, one self-contained HTML file each;
//! - [`raster`]: top-down RGB frames of an env (Python's `rgb_array`);
//! - [`trace`]: open-loop control files in, state traces out (the
//!   validation path against MuJoCo).

pub mod bench;
pub mod cli;
pub mod episode;
pub mod raster;
pub mod render;
pub mod replay;
pub mod trace;
