//! sunsky's renderers and what is built from them: the digital and camera views, object
//! insertion, the real-time loop, photo mode and the sun search.
//!
//! Brief overview, one concern a module:
//! - [`renderer`]: the owners of one frame's work (context, views, insertion, the loop's
//!   parts, bounce light), each with its passes and targets;
//! - [`frame_loop`]: the real-time loop (frames in flight, async capture, the estimation worker);
//! - [`insert`]: inserting an object into a rendered camera view and scoring it;
//! - [`photo`]: photo mode: the light of a photograph of the twin, and an object inserted into it;
//! - [`sun_search`]: the sun's direction from a photo's shadows;
//! - [`timings`]: where the time goes, phase by phase;
//! - [`bake`]: photo mode's twin bake, a digital view's parts kept in a cache between runs.

pub mod bake;
pub mod frame_loop;
pub mod insert;
pub mod photo;
pub mod renderer;
pub mod sun_search;
pub mod timings;
