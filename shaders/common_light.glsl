// Shared by the shadow and visibility passes: the light record and the orthographic projection.
// Keep in sync with src/hemisphere.rs (LightGpu, project).
struct Light {
    vec4 right; // image-plane x axis; w: 0, or red's sky weight (sky_visibility_rgb.frag)
    vec4 up;    // image-plane y axis; w: 0, or blue's sky weight (sky_visibility_rgb.frag)
    vec4 dir;   // unit vector towards the light; w: the sky's weight f(d) (green's there)
};

// x, y in [-1, 1] over the scene's bounding sphere (centre c, half extent r); z in [0, 1], 0 nearest the light.
// Takes the axes, not a Light: passing the struct by value makes glslang emit OpCopyLogical,
// which naga's SPIR-V front end does not accept.
vec3 light_project(vec3 right, vec3 up, vec3 dir, vec3 c, float r, vec3 p) {
    vec3 q = p - c;
    return vec3(dot(q, right) / r, dot(q, up) / r, (r - dot(q, dir)) / (2.0 * r));
}
