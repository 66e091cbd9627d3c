#version 450
// Real-time capture: exactly what the estimator needs, packed, written by this shader straight
// into a mapped staging slot (no image copy, no second host copy). Per pixel two vec4s:
//   packed[2i]     = (rho.r, rho.g, rho.b, c)
//   packed[2i + 1] = (L.r, L.g, L.b, s * max(0, n.l))
// c = -1 marks a pixel without geometry (background). Read by estimator::estimate_packed.
layout(local_size_x = 8, local_size_y = 8) in;

layout(set = 0, binding = 0) uniform texture2D albedo_img;
layout(set = 0, binding = 1) uniform texture2D normal_img;
layout(set = 0, binding = 2) uniform texture2D sun_shadow_img;
layout(set = 0, binding = 3) uniform texture2D sky_visibility_img;
layout(set = 0, binding = 4) uniform texture2D radiance_img;
layout(set = 0, binding = 5) uniform sampler nearest;
layout(std430, set = 0, binding = 6) writeonly buffer Packed { vec4 packed[]; };

layout(push_constant) uniform Push {
    vec4 sun_dir;   // unit vector to the sun
    uvec4 size;     // x: width, y: height, z: first vec4 of this capture's slot
} pc;

#define FETCH(img, px) texelFetch(sampler2D(img, nearest), px, 0)

void main() {
    uvec2 g = gl_GlobalInvocationID.xy;
    if (g.x >= pc.size.x || g.y >= pc.size.y) return;
    ivec2 px = ivec2(g);
    uint i = pc.size.z + 2u * (g.y * pc.size.x + g.x);
    vec4 nrm = FETCH(normal_img, px);
    if (nrm.w < 0.5) {
        packed[i] = vec4(0.0, 0.0, 0.0, -1.0);
        packed[i + 1u] = vec4(0.0);
        return;
    }
    float ndl = max(0.0, dot(normalize(nrm.xyz), pc.sun_dir.xyz));
    float s = clamp(FETCH(sun_shadow_img, px).r, 0.0, 1.0);
    float c = clamp(FETCH(sky_visibility_img, px).r, 0.0, 1.0);
    packed[i] = vec4(FETCH(albedo_img, px).rgb, c);
    packed[i + 1u] = vec4(FETCH(radiance_img, px).rgb, s * ndl);
}
