// Flat-coloured triangles or lines: glass faces (alpha per face from the view), container
// edges in "wire", plain liquid sides, faucets.
#if defined VERTEX_SHADER
uniform mat4 mvp;
in vec3 in_pos;
in vec4 in_rgba;
out vec4 v_rgba;
void main() {
    gl_Position = mvp * vec4(in_pos, 1.0);
    v_rgba = in_rgba;
}
#elif defined FRAGMENT_SHADER
in vec4 v_rgba;
out vec4 f_colour;
void main() {
    f_colour = v_rgba;
}
#endif
