#version 450
#extension GL_GOOGLE_include_directive : require
#include "model.glsl"
// Real-time composite of the inserted object into the camera view with the newest estimate
// (La, Ld): the same rule as insert::composite on the CPU (both from the model: model.glsl and
// crates/model/src/model.rs).
//   object pixels: rho/pi (La c_after + Ld s_after max(0, n.l))
//   scene pixels:  camera radiance * E_after / E_before, E = La c + Ld s max(0, n.l)
//                  (where E_before ~ 0: add rho/pi (E_after - E_before))
// c comes from the insertion's cached visibilities (static geometry), s from this frame's sun.
// With bounce light (bounce.x = 1, issue 17) E gains La b_sky + Ld b_sun: before from the
// scene's bounce cache, after (and the object's own) from the cache made with the object.
layout(set = 0, binding = 0) uniform texture2D radiance_img;   // camera view, before insertion
layout(set = 0, binding = 1) uniform texture2D albedo_img;     // after view (w = 2: object)
layout(set = 0, binding = 2) uniform texture2D normal_img;     // after view (w = 0: background)
layout(set = 0, binding = 3) uniform texture2D sky_vis_img;    // zw: c_before, c_after (cached)
layout(set = 0, binding = 4) uniform texture2D sun_vis_img;    // xy: s_before, s_after (this frame)
layout(set = 0, binding = 5) uniform sampler nearest;
layout(std430, set = 0, binding = 6) readonly buffer BounceBefore { vec4 bounce_before[]; }; // per point: sky, sun
layout(std430, set = 0, binding = 7) readonly buffer BounceAfter { vec4 bounce_after[]; };

layout(push_constant) uniform Push {
    vec4 la;      // estimated sky irradiance (rgb); w: 1 when an estimate exists
    vec4 ld;      // estimated sun irradiance (rgb)
    vec4 sun_dir; // unit vector to the sun; w: epsilon below which E_before counts as zero
    uvec4 bounce; // x: 1 with bounce light, y: first point of the halves in use, z: image width, w: sun up
} pc;

layout(location = 0) out vec4 out_frame;

#define FETCH(img, px) texelFetch(sampler2D(img, nearest), px, 0)

void main() {
    ivec2 px = ivec2(gl_FragCoord.xy);
    vec3 before = FETCH(radiance_img, px).rgb;
    vec4 nrm = FETCH(normal_img, px);
    if (pc.la.w < 0.5 || nrm.w < 0.5) { out_frame = vec4(before, 1.0); return; }
    vec4 alb = FETCH(albedo_img, px);
    vec2 c = FETCH(sky_vis_img, px).zw;
    vec2 s = FETCH(sun_vis_img, px).xy;
    float sun_after = sun_term(s.y, nrm.xyz, pc.sun_dir.xyz);
    // Bounce light per unit La and Ld, after and before: the column terms (zero without: E is
    // then bit for bit La c + Ld sun). The order of operations is insert::composite's.
    vec3 sky_a = vec3(0.0), sun_a = vec3(0.0), sky_b = vec3(0.0), sun_b = vec3(0.0);
    if (pc.bounce.x != 0u) {
        uint k = pc.bounce.y + uint(px.y) * pc.bounce.z + uint(px.x);
        sky_a = bounce_after[2u * k].rgb;
        sky_b = bounce_before[2u * k].rgb;
        if (pc.bounce.w != 0u) {
            sun_a = bounce_after[2u * k + 1u].rgb;
            sun_b = bounce_before[2u * k + 1u].rgb;
        }
    }
    Columns after = columns_with_terms(c.y, sun_after, sky_a, sun_a);
    if (alb.w > 1.5) { out_frame = vec4(model_radiance(alb.rgb, pc.la.rgb, pc.ld.rgb, after), 1.0); return; }
    Columns before_cols = columns_with_terms(c.x, sun_term(s.x, nrm.xyz, pc.sun_dir.xyz), sky_b, sun_b);
    vec3 ea = irradiance(pc.la.rgb, pc.ld.rgb, after);
    vec3 eb = irradiance(pc.la.rgb, pc.ld.rgb, before_cols);
    out_frame = vec4(composite_scene(before, alb.rgb, eb, ea, pc.sun_dir.w), 1.0);
}
