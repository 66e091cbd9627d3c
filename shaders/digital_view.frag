#version 450
// Digital view G-buffer: albedo (linear, unlit), world-space unit normal facing the camera, and
// world position with view depth. Normal w = 1 marks foreground, albedo w is 1 + m / 4096 for the
// scene's material m (sunsky_model::materials::label_alpha) and 2 for an inserted object; the
// clear (all zero) marks background.
layout(location = 0) in vec3 v_world;
layout(location = 1) in vec3 v_normal;
layout(location = 2) in vec2 v_uv;

// Separate image and sampler (not a combined sampler2D): naga's SPIR-V reader needs them apart.
layout(set = 0, binding = 0) uniform texture2D albedo_map; // sRGB format: sampling returns linear
layout(set = 0, binding = 1) uniform sampler albedo_sampler;

layout(push_constant) uniform Push {
    mat4 view_proj;
    vec4 colour;
    vec4 camera_pos;
    vec4 camera_fwd;
} pc;

layout(location = 0) out vec4 out_albedo;
layout(location = 1) out vec4 out_normal;
layout(location = 2) out vec4 out_position;

void main() {
    vec3 rho = texture(sampler2D(albedo_map, albedo_sampler), v_uv).rgb;
    // Interpolated normals are renormalised; a degenerate one falls back to the face normal,
    // so no NaN ever reaches the G-buffer.
    float len = length(v_normal);
    vec3 n = len > 1e-8 ? v_normal / len : normalize(cross(dFdx(v_world), dFdy(v_world)));
    // Surfaces are two-sided: light the side the camera sees.
    if (dot(n, pc.camera_pos.xyz - v_world) < 0.0) n = -n;
    out_albedo = vec4(rho * pc.colour.rgb, pc.colour.a); // a: 1 + m / 4096 scene, 2 inserted object
    out_normal = vec4(n, 1.0);
    out_position = vec4(v_world, dot(v_world - pc.camera_pos.xyz, pc.camera_fwd.xyz));
}
