#version 450
// Depth of one directional light (the sun, or one hemisphere light in the one-pass-per-layer
// path): the light index comes from the push constant.
#extension GL_GOOGLE_include_directive : require
#include "common_light.glsl"

layout(location = 0) in vec3 in_position;
layout(std430, set = 0, binding = 0) readonly buffer Lights { Light lights[]; };
layout(push_constant) uniform Push {
    vec4 centre_extent; // scene bounding sphere centre, half extent
    uint light_index;   // absolute index into lights[]
} pc;

void main() {
    uint i = pc.light_index;
    vec3 s = light_project(lights[i].right.xyz, lights[i].up.xyz, lights[i].dir.xyz, pc.centre_extent.xyz, pc.centre_extent.w, in_position);
    gl_Position = vec4(s.xy, s.z, 1.0);
}
