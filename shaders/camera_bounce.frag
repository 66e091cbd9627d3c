#version 450
// Real-time loop, bounce light (issue 17): the camera view's interreflected light, added to
// camera_view.frag's direct light (additive blending): rho/pi (La b_sky + Ld b_sun), with b from
// the loop's bounce cache (renderer::loop_bounce) at this pixel of the digital view. The loop's
// camera view is sunsky's own world: it holds the same cached bounce light the estimate's
// columns carry (the path-traced photos are the independent reference; docs/bounce-light.md).
#extension GL_GOOGLE_include_directive : require
#include "model.glsl"

layout(set = 0, binding = 0) uniform texture2D albedo_img;  // digital view
layout(set = 0, binding = 1) uniform texture2D normal_img;  // digital view (w = 0: background)
layout(set = 0, binding = 2) uniform sampler nearest;
layout(std430, set = 0, binding = 3) readonly buffer Bounce { vec4 bounce[]; }; // per point: sky, sun

layout(push_constant) uniform Push {
    vec4 la;      // true sky irradiance (rgb)
    vec4 ld;      // true sun irradiance (rgb)
    uvec4 at;     // x: first point of the half in use, y: image width, z: sun up
} pc;

layout(location = 0) out vec4 out_radiance;

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec4 nrm = texelFetch(sampler2D(normal_img, nearest), px, 0);
    if (nrm.w < 0.5) { out_radiance = vec4(0.0); return; }
    vec3 rho = texelFetch(sampler2D(albedo_img, nearest), px, 0).rgb;
    uint k = pc.at.x + uint(px.y) * pc.at.y + uint(px.x);
    vec3 sun = pc.at.z != 0u ? bounce[2u * k + 1u].rgb : vec3(0.0);
    // The model's bounce part alone (its columns' terms, c and the sun term 0): added by
    // blending onto camera_view.frag's direct light.
    out_radiance = vec4(model_radiance(rho, pc.la.rgb, pc.ld.rgb, Columns(bounce[2u * k].rgb, sun)), 0.0);
}
