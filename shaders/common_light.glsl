// Shared by the shadow and visibility passes: the light record and the orthographic projection.
// Keep in sync with src/hemisphere.rs (LightGpu, project).
struct Light {
    vec4 right; // image-plane x axis
    vec4 up;    // image-plane y axis
    vec4 dir;   // unit vector towards the light
};

// x, y in [-1, 1] over the scene's bounding sphere (centre c, half extent r); z in [0, 1], 0 nearest the light.
vec3 light_project(Light l, vec3 c, float r, vec3 p) {
    vec3 q = p - c;
    return vec3(dot(q, l.right.xyz) / r, dot(q, l.up.xyz) / r, (r - dot(q, l.dir.xyz)) / (2.0 * r));
}
