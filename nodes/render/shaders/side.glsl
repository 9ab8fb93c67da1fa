// Front side faces of the liquid body, texture-mapped with their DCS buffer fragments.
#if defined VERTEX_SHADER
uniform mat4 mvp;
in vec3 in_pos;
in vec2 in_uv;
in float in_shade;           // brightness of the face, from its angle to the view
out vec2 v_uv;
out float v_shade;
void main() {
    gl_Position = mvp * vec4(in_pos, 1.0);
    v_uv = in_uv;
    v_shade = in_shade;
}
#elif defined FRAGMENT_SHADER
uniform sampler2D side;      // DCS buffer rgba: row 0 at the level, column 0 at the WS origin
in vec2 v_uv;
in float v_shade;
out vec4 f_colour;
void main() {
    vec4 c = texture(side, v_uv);
    f_colour = vec4(c.rgb * v_shade, c.a);
}
#endif
