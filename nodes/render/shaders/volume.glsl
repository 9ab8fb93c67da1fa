// The liquid body ray-marched through its volume colour field (DESIGN 4.3): each front face
// fragment is where a ray from the eye enters the body; the ray is marched to where it leaves
// (the body is convex: the nearest of its planes ahead), front to back, with absorption.
// A container dipped in it (a guest) splits a ray that meets it: the liquid in front of the
// guest is drawn after the guest (segment 1), the liquid behind it before (segment 0), so that
// an empty cup dipped in shows the liquid below it.
#if defined VERTEX_SHADER
uniform mat4 mvp;
in vec3 in_pos;
out vec3 v_world;
void main() {
    gl_Position = mvp * vec4(in_pos, 1.0);
    v_world = in_pos;
}
#elif defined FRAGMENT_SHADER
#define MAX_BODY_PLANES 64
uniform sampler3D volume;    // rgb x activity, activity: the body's voxels (layers.VolumeLayer)
uniform vec3 eye;            // world, m
uniform mat3 to_body;        // world to body rotation (R^T)
uniform vec3 base;           // the body frame's origin in the world, m
uniform vec3 corner;         // the texture's corner in the body frame, m
uniform vec3 extent;         // the texture's size in the body frame, m
uniform vec4 planes[MAX_BODY_PLANES];  // the liquid body: inside is dot(xyz, p) <= w (world)
uniform int plane_count;
#define MAX_GUESTS 4
uniform vec4 guest_planes[MAX_BODY_PLANES];  // the guests' outer solids, one after another (world)
uniform int guest_end[MAX_GUESTS];           // where each guest's planes end in guest_planes
uniform int guest_count;
uniform float sigma;         // extinction, 1/m: a ray through 1/sigma of liquid is 63 % covered
uniform float step_length;   // m, at most; the ray's length is cut in equal steps
uniform int max_steps;
uniform int segment;         // 1: from the eye's side to the first guest met (all the ray if
                             // none); 0: from where that guest ends to the far side, else nothing
in vec3 v_world;
out vec4 f_colour;
void main() {
    vec3 dir = normalize(v_world - eye);
    float t_exit = 1e9;
    for (int i = 0; i < plane_count; ++i) {
        float along = dot(planes[i].xyz, dir);
        if (along > 1e-6) t_exit = min(t_exit, (planes[i].w - dot(planes[i].xyz, v_world)) / along);
    }
    // the first guest the ray meets (entered at 0: it starts in one), and where it leaves it;
    // the voxels' hole would let the ray pass through a guest as if it were liquid-free
    float meet = 1e9, leave = 1e9;
    int first = 0;
    for (int g = 0; g < guest_count; ++g) {
        float t_in = 0.0, t_out = 1e9;
        for (int i = first; i < guest_end[g]; ++i) {
            float along = dot(guest_planes[i].xyz, dir);
            float gap = guest_planes[i].w - dot(guest_planes[i].xyz, v_world);
            if (abs(along) < 1e-9) {
                if (gap < 0.0) t_out = -1.0;  // parallel and outside: the ray misses it
            } else if (along > 0.0) {
                t_out = min(t_out, gap / along);
            } else {
                t_in = max(t_in, gap / along);
            }
        }
        if (t_in <= t_out && t_in < meet) {
            meet = t_in;
            leave = t_out;
        }
        first = guest_end[g];
    }
    float t_start = 0.0;
    if (segment == 1) {
        t_exit = min(t_exit, meet);
    } else {
        if (meet >= t_exit) discard;  // no guest on this ray: segment 1 draws all of it
        t_start = leave;
    }
    float span = clamp(t_exit - t_start, 0.0, step_length * float(max_steps));
    int steps = max(1, int(ceil(span / step_length)));
    float dt = span / float(steps);
    // the ray in texture coordinates: its first sample and the step between two
    vec3 start = (to_body * (v_world + dir * (t_start + 0.5 * dt) - base) - corner) / extent;
    vec3 stride = (to_body * dir) * dt / extent;
    float opacity = 1.0 - exp(-sigma * dt);  // of a step through liquid
    vec3 colour = vec3(0.0);  // a sample with no liquid (alpha 0) adds nothing, whatever it is
    vec3 seen = vec3(0.0);
    float covered = 0.0;
    for (int k = 0; k < steps; ++k) {
        vec4 texel = texture(volume, start + float(k) * stride);
        if (texel.a > 1e-4) colour = texel.rgb / texel.a;
        // liquid where the voxels are: none in a hole (a container dipped in), less at the rim
        float alpha = opacity * texel.a;
        seen += (1.0 - covered) * alpha * colour;
        covered += (1.0 - covered) * alpha;
        if (covered > 0.996) break;
    }
    f_colour = vec4(seen / max(covered, 1e-6), covered);
}
#endif
