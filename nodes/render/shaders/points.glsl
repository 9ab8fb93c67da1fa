// Free-falling particles as round sprites, sized in metres with perspective.
#if defined VERTEX_SHADER
uniform mat4 mvp;
uniform float size;          // sprite diameter in pixels at 1 m from the eye
in vec3 in_pos;
in vec4 in_rgba;
out vec4 v_rgba;
void main() {
    gl_Position = mvp * vec4(in_pos, 1.0);
    gl_PointSize = max(size / gl_Position.w, 2.0);
    v_rgba = in_rgba;
}
#elif defined FRAGMENT_SHADER
in vec4 v_rgba;
out vec4 f_colour;
void main() {
    vec2 d = gl_PointCoord * 2.0 - 1.0;
    if (dot(d, d) > 1.0) discard;
    f_colour = v_rgba;
}
#endif
