#version 450
// One batch of hemisphere lights under every sky `--sky auto` compares, in one pass: as
// sky_visibility_rgb.frag, but each light's visibility (the shadow fetch) is weighted by 16
// shapes at once, lane k of location q taking weight cand[4h + q][k] (h the light's index in
// the hemisphere, crates/gpu/src/passes/sky_candidates.rs). Each lane's sum is formed as
// sky_visibility.frag forms its one (ndl * f * V, in light order): a lane holds the bits that
// pass gives under that shape.
#extension GL_GOOGLE_include_directive : require
#include "common_light.glsl"
#include "common_fullscreen.glsl"

// 4 vec4 per hemisphere light (the most lights: 1024), bound whole.
layout(std140, set = 0, binding = 11) uniform CandidateWeights { vec4 cand[4096]; };

layout(location = 0) out vec4 out_0;
layout(location = 1) out vec4 out_1;
layout(location = 2) out vec4 out_2;
layout(location = 3) out vec4 out_3;

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec4 nrm = FETCH(normal_img, px);
    vec4 s0 = vec4(0.0), s1 = vec4(0.0), s2 = vec4(0.0), s3 = vec4(0.0);
    if (nrm.w < 0.5) { out_0 = s0; out_1 = s1; out_2 = s2; out_3 = s3; return; }
    vec3 n = nrm.xyz;
    vec3 p = FETCH(position_img, px).xyz;
    uint w0 = pc.batch.x - pc.batch.z; // this draw's first light in the window
    uint h0 = pc.batch.x - 1u;         // ... in the hemisphere (record 0 is the sun's)
    for (uint i = 0u; i < pc.batch.y; ++i) {
        uint w = w0 + i;
        float ndl = dot(n, window[w].dir.xyz);
        if (ndl <= 0.0) continue; // below the surface's horizon: weight 0, skip the fetch
        vec3 c = window_coords(w, p, n);
        float v = texture(sampler2DArrayShadow(hemisphere_maps, compare), vec4(c.xy, float(pc.batch.w + i), c.z));
        uint h = 4u * (h0 + i);
        s0 += ndl * cand[h] * v;
        s1 += ndl * cand[h + 1u] * v;
        s2 += ndl * cand[h + 2u] * v;
        s3 += ndl * cand[h + 3u] * v;
    }
    out_0 = s0 * pc.weight.x;
    out_1 = s1 * pc.weight.x;
    out_2 = s2 * pc.weight.x;
    out_3 = s3 * pc.weight.x;
}
