#version 450
// One batch of hemisphere lights under a shaped sky, all three channels' shapes in one pass:
// as sky_visibility.frag, but each light's visibility (the shadow fetch, the costly part) is
// weighted three times: green's shape f_G = dir.w into c (location 0, the digital view's c),
// red's f_R = right.w and blue's f_B = up.w into their own targets (src/sky.rs,
// ShapeChannel::GreenRedBlue). The sums are formed as sky_visibility.frag forms its one.
#extension GL_GOOGLE_include_directive : require
#include "common_light.glsl"
#include "common_fullscreen.glsl"

layout(location = 0) out float out_sky_green;
layout(location = 1) out float out_sky_red;
layout(location = 2) out float out_sky_blue;

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec4 nrm = FETCH(normal_img, px);
    if (nrm.w < 0.5) { out_sky_green = 0.0; out_sky_red = 0.0; out_sky_blue = 0.0; return; }
    vec3 n = nrm.xyz;
    vec3 p = FETCH(position_img, px).xyz;
    float green = 0.0;
    float red = 0.0;
    float blue = 0.0;
    uint w0 = pc.batch.x - pc.batch.z; // this draw's first light in the window
    for (uint i = 0u; i < pc.batch.y; ++i) {
        uint w = w0 + i;
        float ndl = dot(n, window[w].dir.xyz);
        if (ndl <= 0.0) continue; // below the surface's horizon: weight 0, skip the fetch
        vec3 c = window_coords(w, p, n);
        float v = texture(sampler2DArrayShadow(hemisphere_maps, compare), vec4(c.xy, float(pc.batch.w + i), c.z));
        green += ndl * window[w].dir.w * v;
        red += ndl * window[w].right.w * v;
        blue += ndl * window[w].up.w * v;
    }
    out_sky_green = green * pc.weight.x;
    out_sky_red = red * pc.weight.x;
    out_sky_blue = blue * pc.weight.x;
}
