#version 450
// One batch of hemisphere lights: adds (2/N) * sum_i V_i * f_i * max(0, n.d_i) over the batch to
// the sky-visibility target (additive blending), so any N fits a fixed-size shadow-map array.
// f_i = lights[i].dir.w: the sky's relative radiance towards d_i (src/sky.rs; 1 when uniform).
#extension GL_GOOGLE_include_directive : require
#include "common_light.glsl"
#include "common_fullscreen.glsl"

layout(location = 0) out float out_sky;

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec4 nrm = FETCH(normal_img, px);
    if (nrm.w < 0.5) { out_sky = 0.0; return; }
    vec3 n = nrm.xyz;
    vec3 p = FETCH(position_img, px).xyz;
    float sum = 0.0;
    uint w0 = pc.batch.x - pc.batch.z; // this draw's first light in the window
    for (uint i = 0u; i < pc.batch.y; ++i) {
        uint w = w0 + i;
        float ndl = dot(n, window[w].dir.xyz);
        if (ndl <= 0.0) continue; // below the surface's horizon: weight 0, skip the fetch
        vec3 c = window_coords(w, p, n);
        float layer = float(pc.batch.w + i);
        sum += ndl * window[w].dir.w * texture(sampler2DArrayShadow(hemisphere_maps, compare), vec4(c.xy, layer, c.z));
    }
    out_sky = sum * pc.weight.x;
}
