// Workgroup-wide exclusive prefix sum from subgroup scans; call in uniform control flow.
#ifndef SCAN_GLSL
#define SCAN_GLSL

#extension GL_KHR_shader_subgroup_basic : require
#extension GL_KHR_shader_subgroup_arithmetic : require

#define SCAN_MAX_SUBGROUPS 64u

shared uint scan_partials[SCAN_MAX_SUBGROUPS];

// Exclusive prefix sum of one value per invocation; `total` gets the workgroup's sum.
uint workgroup_exclusive_add(uint value, out uint total) {
    uint within = subgroupExclusiveAdd(value);
    if (gl_SubgroupInvocationID == gl_SubgroupSize - 1u) scan_partials[gl_SubgroupID] = within + value;
    barrier();
    uint before = 0u;
    total = 0u;
    for (uint sg = 0u; sg < gl_NumSubgroups; ++sg) {
        uint partial = scan_partials[sg];
        if (sg < gl_SubgroupID) before += partial;
        total += partial;
    }
    barrier();
    return before + within;
}

#endif
