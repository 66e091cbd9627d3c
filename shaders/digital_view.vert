#version 450
// Digital view G-buffer: world position, normal and texture coordinates of every visible point.
layout(location = 0) in vec3 in_position;
layout(location = 1) in vec3 in_normal;
layout(location = 2) in vec2 in_uv;

layout(push_constant) uniform Push {
    mat4 view_proj;
    vec4 colour;     // linear diffuse reflectance of the material
    vec4 camera_pos;
    vec4 camera_fwd;
} pc;

layout(location = 0) out vec3 v_world;
layout(location = 1) out vec3 v_normal;
layout(location = 2) out vec2 v_uv;

void main() {
    v_world = in_position;
    v_normal = in_normal;
    v_uv = in_uv;
    gl_Position = pc.view_proj * vec4(in_position, 1.0);
}
