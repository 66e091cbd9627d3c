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
    for (uint i = 0u; i < pc.batch.y; ++i) {
        uint li = pc.batch.x + i;
        float ndl = dot(n, lights[li].dir.xyz);
        if (ndl <= 0.0) continue; // below the surface's horizon: weight 0, skip the fetch
        vec3 c = shadow_coords(li, p, n);
        sum += ndl * lights[li].dir.w * texture(sampler2DArrayShadow(hemisphere_maps, compare), vec4(c.xy, float(i), c.z));
    }
    out_sky = sum * pc.weight.x;
}
