#version 450
// Bounce maps: keeps only the faces that look away from the map's eye (n.d < 0), so that each
// texel holds, of the surfaces on the line through it, the outermost one facing back along -d:
// the face a point behind it sees when it looks towards d. For closed meshes with outward
// normals (and a ground seen from above) that face is the one light leaves towards the point.
// The same maps serve as shadow maps (an occluder's near face is kept), without self-shadowing.
layout(location = 0) in vec3 v_normal;
layout(location = 1) in vec2 v_uv;
layout(location = 2) flat in uint v_dir;

layout(set = 0, binding = 0) uniform texture2D albedo_map; // sRGB format: sampling returns linear
layout(set = 0, binding = 1) uniform sampler albedo_sampler;
struct Light { vec4 right; vec4 up; vec4 dir; };
layout(std430, set = 0, binding = 2) readonly buffer Directions { Light dirs[]; };
layout(push_constant) uniform Push {
    vec4 centre_extent;
    vec4 colour;
    uvec4 layer;
} pc;

layout(location = 0) out vec4 out_albedo;
layout(location = 1) out vec4 out_normal;

void main() {
    float len = length(v_normal);
    if (len < 1e-8) discard;
    vec3 n = v_normal / len;
    if (dot(n, dirs[v_dir].dir.xyz) >= 0.0) discard;
    vec3 rho = texture(sampler2D(albedo_map, albedo_sampler), v_uv).rgb * pc.colour.rgb;
    out_albedo = vec4(rho, 1.0);
    out_normal = vec4(n, 1.0);
}
