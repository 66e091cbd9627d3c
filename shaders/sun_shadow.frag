#version 450
// Sun visibility s in [0, 1] of every foreground pixel (2x2 PCF from the compare sampler).
#extension GL_GOOGLE_include_directive : require
#include "common_light.glsl"
#include "common_fullscreen.glsl"

layout(location = 0) out float out_shadow;

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec4 nrm = FETCH(normal_img, px);
    if (nrm.w < 0.5) { out_shadow = 0.0; return; }
    vec3 p = FETCH(position_img, px).xyz;
    vec3 c = shadow_coords(pc.batch.x, p, nrm.xyz);
    out_shadow = texture(sampler2DShadow(sun_map, compare), c);
}
