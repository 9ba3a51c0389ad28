// Bricked ray casting (src/gpu/bricked.rs): shaders/raycast.wgsl with its samples taken from a
// brick pool through a page table over the finest bricks (common/bricks.wgsl) instead of one
// volume texture.

#include "common/bricks.wgsl"
#include "raycast.wgsl"
