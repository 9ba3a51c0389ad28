// Bricked ray casting (src/gpu/bricked.rs): shaders/raycast.wgsl with its samples taken from a
// brick pool through per-level page tables (common/bricks.wgsl) instead of one volume texture.

#include "common/bricks.wgsl"
#include "raycast.wgsl"
