#version 450
// Layered path: one instanced draw per mesh per batch; instance i renders into array layer i
// (gl_Layer from the vertex shader, feature shaderOutputLayer) for light first + i.
#extension GL_GOOGLE_include_directive : require
#extension GL_ARB_shader_viewport_layer_array : require
#include "common_light.glsl"

layout(location = 0) in vec3 in_position;
layout(std430, set = 0, binding = 0) readonly buffer Lights { Light lights[]; };
layout(push_constant) uniform Push {
    vec4 centre_extent;
    uint light_index; // first light of the batch
} pc;

void main() {
    uint i = pc.light_index + uint(gl_InstanceIndex);
    vec3 s = light_project(lights[i].right.xyz, lights[i].up.xyz, lights[i].dir.xyz, pc.centre_extent.xyz, pc.centre_extent.w, in_position);
    gl_Layer = gl_InstanceIndex;
    gl_Position = vec4(s.xy, s.z, 1.0);
}
