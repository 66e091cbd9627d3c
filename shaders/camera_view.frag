#version 450
// Camera view: the synthetic "real world" radiance L = rho/pi * (La*c + Ld*s*max(0, n.l)),
// from the reference-fidelity sun shadow s and sky visibility c. Background sees the sky: La/pi.
#extension GL_GOOGLE_include_directive : require
#include "common_light.glsl"
#include "common_fullscreen.glsl"
#include "model.glsl"

layout(location = 0) out vec4 out_radiance;

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec4 nrm = FETCH(normal_img, px);
    if (nrm.w < 0.5) { out_radiance = vec4(sky_radiance(pc.la.rgb), 1.0); return; }
    vec3 rho = FETCH(albedo_img, px).rgb;
    float s = FETCH(sun_shadow_img, px).r;
    float c = FETCH(sky_visibility_img, px).r;
    out_radiance = vec4(model_radiance(rho, pc.la.rgb, pc.ld.rgb, columns_direct(c, sun_term(s, nrm.xyz, pc.sun_dir.xyz))), 1.0);
}
