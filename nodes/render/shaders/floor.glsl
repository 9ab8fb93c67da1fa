// The floor: a large quad with a procedural checkerboard (tiles in metres).
#if defined VERTEX_SHADER
uniform mat4 mvp;
in vec3 in_pos;
out vec2 v_xz;
void main() {
    gl_Position = mvp * vec4(in_pos, 1.0);
    v_xz = in_pos.xz;
}
#elif defined FRAGMENT_SHADER
uniform float tile;
uniform vec3 light;
uniform vec3 dark;
in vec2 v_xz;
out vec4 f_colour;
void main() {
    ivec2 c = ivec2(floor(v_xz / tile));
    f_colour = vec4(((c.x + c.y) & 1) == 0 ? light : dark, 1.0);
}
#endif
