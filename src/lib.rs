//! voxview: direct volume rendering of medical and scientific scans.
//!
//! | module | what it holds |
//! |---|---|
//! | [`volume`] | the volume model, histogram, loaders and writers, analytic phantoms |
//! | [`camera`] | the orbit camera and the ray through a pixel, shared by every renderer |
//! | [`transfer`] | classification: 1D transfer functions, the thesis's simple TFs, iso layers |
//! | [`render`] | render settings and the sampling/compositing rules every method follows |
//! | [`bricking`] | bricked multi-resolution volumes: levels cut into bricks, which bricks a view needs |
//! | [`skipping`] | the min–max macrocell grid and per-TF occupancy for exact empty-space skipping |
//! | [`slicing`] | proxy geometry for object- and view-aligned texture slicing |
//! | [`cpu`] | the f64 CPU reference renderer |
//! | [`gpu`] | the wgpu renderer: context, the shared volume texture, ray casting, slicing, the workstation's blit and slice-view pipelines |
//! | [`method`] | the rendering methods (one enum), their options, render quality |
//! | [`document`] | the workstation's document without a UI: volume, render and view state, undo, presets |
//! | [`inspect`] | slice inspection without a UI: view axes, zoom/pan maps, window/level, voxel readout |
//! | [`metrics`] | image metrics: RMSE, max error in 8-bit steps, PSNR, FLIP; PNG files |
//! | [`bench`] | time against error for every method and step; CSV, Markdown, PNG plot |
//! | [`cli`] | command-line parsing shared by the subcommands (no rendering, no UI) |
//! | [`ui`] | the workstation: eframe window, docked views, TF editor, compare (the only module that uses egui) |

pub mod bench;
pub mod bricking;
pub mod camera;
pub mod cli;
pub mod cpu;
pub mod document;
pub mod gpu;
pub mod inspect;
pub mod method;
pub mod metrics;
pub mod render;
pub mod skipping;
pub mod slicing;
pub mod transfer;
pub mod ui;
pub mod volume;
