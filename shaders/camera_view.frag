#version 450
// Camera view: the synthetic "real world" radiance L = rho/pi * (La*c + Ld*s*max(0, n.l)),
// from the reference-fidelity sun shadow s and sky visibility c. Background sees the sky: La/pi.
#extension GL_GOOGLE_include_directive : require
#include "common_light.glsl"
#include "common_fullscreen.glsl"

layout(location = 0) out vec4 out_radiance;

const float INV_PI = 0.31830988618379067;

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec4 nrm = texelFetch(normal_tex, px, 0);
    if (nrm.w < 0.5) { out_radiance = vec4(pc.la.rgb * INV_PI, 1.0); return; }
    vec3 rho = texelFetch(albedo_tex, px, 0).rgb;
    float s = texelFetch(sun_shadow_tex, px, 0).r;
    float c = texelFetch(sky_visibility_tex, px, 0).r;
    float ndl = max(0.0, dot(nrm.xyz, pc.sun_dir.xyz));
    out_radiance = vec4(rho * INV_PI * (pc.la.rgb * c + pc.ld.rgb * s * ndl), 1.0);
}
