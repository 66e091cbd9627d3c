#version 450
// Bounce maps, layered: instance i renders the twin as seen from bounce direction i (record M
// is the sun) into array layer offset + i, with its albedo and normal (the surfels a bounce
// gathers from). The scene's maps start at layer 0, an inserted object's at M + 1. Same
// orthographic projection as the shadow maps. A draw's first instance picks the first direction
// (the real-time loop re-renders the sun's layer alone: first instance M, one instance).
#extension GL_GOOGLE_include_directive : require
#extension GL_ARB_shader_viewport_layer_array : require
#include "common_light.glsl"

layout(location = 0) in vec3 in_position;
layout(location = 1) in vec3 in_normal;
layout(location = 2) in vec2 in_uv;
layout(std430, set = 0, binding = 2) readonly buffer Directions { Light dirs[]; };
layout(push_constant) uniform Push {
    vec4 centre_extent; // scene bounding sphere centre, half extent
    vec4 colour;        // linear diffuse reflectance of the material
    uvec4 layer;        // x: first layer (0: the scene's maps, M + 1: the object's)
} pc;

layout(location = 0) out vec3 v_normal;
layout(location = 1) out vec2 v_uv;
layout(location = 2) flat out uint v_dir;

void main() {
    uint i = uint(gl_InstanceIndex);
    vec3 s = light_project(dirs[i].right.xyz, dirs[i].up.xyz, dirs[i].dir.xyz, pc.centre_extent.xyz, pc.centre_extent.w, in_position);
    v_normal = in_normal;
    v_uv = in_uv;
    v_dir = i;
    gl_Layer = int(pc.layer.x) + gl_InstanceIndex;
    gl_Position = vec4(s.xy, s.z, 1.0);
}
