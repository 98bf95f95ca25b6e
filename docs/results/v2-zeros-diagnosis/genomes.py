"""Which input->output links the prepared populations have (blue inputs: 1002, 1005, 1008)."""
import json, collections
for net in ("P", "H"):
    d = json.load(open(f"/tmp/zerodiag/prepared/prepared/{net}.json"))
    print("==", net)
    for i, isl in enumerate(d["islands"]):
        cnt = collections.Counter(); nl = []; nn = []
        for m in isl:
            g = m["genome"]; nl.append(len(g["links"])); nn.append(len(g["nodes"]))
            srcs = {l[0] for l in g["links"]}
            for s in srcs:
                cnt[s] += 1
        fit = [ (2*m["record"]["own_score"]+m["record"]["offspring_score_sum"])/(2+m["record"]["offspring_weight_sum"]) for m in isl]
        print(f" island {i}: links {nl} nodes {nn}")
        print("   members having a link from input k:", {k - 1000: cnt.get(k, 0) for k in range(1000, 1012)})
        print("   fitness", [round(f, 1) for f in fit])
