#!/usr/bin/env python3
"""Writes sentence-transformers all-mpnet-base-v2 as an ONNX graph, from its safetensors.

No ONNX export of this model is on any package registry, and an export through PyTorch needs
PyTorch. This builds the same network (HF `MPNetModel`: embeddings, 12 layers of attention
with MPNet's relative position bias, GELU feed-forward, post-LayerNorm) node by node with the
`onnx` package and the weights as they are. Inputs are those of the MiniLM export the project
already runs: `input_ids`, `attention_mask` and `token_type_ids` (int64 [batch, tokens]; the
last is unused, MPNet has no segments); output `last_hidden_state` (float [batch, tokens,
768]), to be mean-pooled over the mask and normalised, as sentence-transformers does.

    python3 deploy/mpnet-to-onnx.py MODEL_DIR OUT.onnx [--check]

`--check` compares the graph, run by onnxruntime, with a NumPy forward pass of the same
weights on a few sentences (needs onnxruntime).
"""
import math
import sys

import numpy as np
import onnx
from onnx import TensorProto, helper, numpy_helper
from safetensors.numpy import load_file

HEADS, HEAD_DIM, HIDDEN, BUCKETS, MAX_DISTANCE, MAX_TOKENS, PAD = 12, 64, 768, 32, 128, 128, 1


def bucket(relative):
    """MPNet's relative position bucket (bidirectional, 32 buckets, max distance 128)."""
    n = -relative
    half = BUCKETS // 2
    ret = (n < 0).astype(np.int64) * half
    n = np.abs(n)
    exact = half // 2
    large = exact + (np.log(np.maximum(n, 1) / exact) / math.log(MAX_DISTANCE / exact) * (half - exact)).astype(np.int64)
    large = np.minimum(large, half - 1)
    return ret + np.where(n < exact, n, large)


def weights(model_dir):
    w = load_file(f"{model_dir}/model.safetensors")
    prefix = "mpnet." if any(k.startswith("mpnet.") for k in w) else ""
    return lambda k: w[prefix + k].astype(np.float32)


def position_bias(g):
    pos = np.arange(MAX_TOKENS)
    table = g("encoder.relative_attention_bias.weight")[bucket(pos[None, :] - pos[:, None])]  # T, T, H
    return np.ascontiguousarray(table.transpose(2, 0, 1)[None])  # 1, H, T, T


def build(model_dir, out):
    g = weights(model_dir)
    layers = 1 + max(int(k.split(".")[2]) for k in load_file(f"{model_dir}/model.safetensors") if ".layer." in k)
    nodes, inits = [], []
    counter = [0]

    def const(name, array):
        inits.append(numpy_helper.from_array(np.asarray(array), name))
        return name

    def node(op, inputs, **attrs):
        counter[0] += 1
        name = f"{op.lower()}_{counter[0]}"
        nodes.append(helper.make_node(op, inputs, [name], name=name, **attrs))
        return name

    def linear(x, prefix):
        wt = const(f"{prefix}.weight_t", g(f"{prefix}.weight").T.copy())
        return node("Add", [node("MatMul", [x, wt]), const(f"{prefix}.bias", g(f"{prefix}.bias"))])

    def layer_norm(x, prefix):
        return node(
            "LayerNormalization",
            [x, const(f"{prefix}.weight", g(f"{prefix}.weight")), const(f"{prefix}.bias", g(f"{prefix}.bias"))],
            axis=-1,
            epsilon=1e-5,
        )

    # Positions count the real tokens from PAD + 1, as HF does from the ids; right padding.
    mask_f = node("Cast", ["attention_mask"], to=TensorProto.FLOAT)
    positions = node(
        "Add",
        [node("Mul", [node("CumSum", ["attention_mask", const("axis1", np.array(1, np.int64))]), "attention_mask"]),
         const("pad", np.array(PAD, np.int64))],
    )
    x = node(
        "Add",
        [node("Gather", [const("word_embeddings", g("embeddings.word_embeddings.weight")), "input_ids"]),
         node("Gather", [const("position_embeddings", g("embeddings.position_embeddings.weight")), positions])],
    )
    x = layer_norm(x, "embeddings.LayerNorm")
    # Relative position bias for the batch's length: a slice of the 128 × 128 table.
    tokens = node("Gather", [node("Shape", ["input_ids"]), const("one", np.array(1, np.int64))], axis=0)
    tokens1 = node("Unsqueeze", [tokens, const("axes0", np.array([0], np.int64))])
    zeros = const("zeros2", np.array([0, 0], np.int64))
    ends = node("Concat", [tokens1, tokens1], axis=0)
    bias = node("Slice", [const("position_bias", position_bias(g)), zeros, ends, const("axes23", np.array([2, 3], np.int64))])
    # Masked keys: −1e9 before the softmax. [B, 1, 1, T]
    keep = node("Unsqueeze", [mask_f, const("axes12", np.array([1, 2], np.int64))])
    additive = node("Mul", [node("Sub", [const("onef", np.array(1.0, np.float32)), keep]), const("neg", np.array(-1e9, np.float32))])
    attn_bias = node("Add", [bias, additive])
    split = const("split_heads", np.array([0, 0, HEADS, HEAD_DIM], np.int64))
    merge = const("merge_heads", np.array([0, 0, HIDDEN], np.int64))
    scale = const("scale", np.array(1.0 / math.sqrt(HEAD_DIM), np.float32))
    half = const("half", np.array(0.5, np.float32))
    inv_sqrt2 = const("inv_sqrt2", np.array(1.0 / math.sqrt(2.0), np.float32))
    for i in range(layers):
        p = f"encoder.layer.{i}"
        heads = lambda name, perm: node("Transpose", [node("Reshape", [linear(x, f"{p}.attention.attn.{name}"), split])], perm=perm)
        q = heads("q", [0, 2, 1, 3])
        k = heads("k", [0, 2, 3, 1])
        v = heads("v", [0, 2, 1, 3])
        scores = node("Add", [node("Mul", [node("MatMul", [q, k]), scale]), attn_bias])
        context = node("MatMul", [node("Softmax", [scores], axis=-1), v])
        context = node("Reshape", [node("Transpose", [context], perm=[0, 2, 1, 3]), merge])
        a = layer_norm(node("Add", [linear(context, f"{p}.attention.attn.o"), x]), f"{p}.attention.LayerNorm")
        h = linear(a, f"{p}.intermediate.dense")
        # Exact GELU: x/2 (1 + erf(x/√2)).
        h = node("Mul", [node("Mul", [h, half]), node("Add", [const(f"one_{i}", np.array(1.0, np.float32)), node("Erf", [node("Mul", [h, inv_sqrt2])])])])
        x = layer_norm(node("Add", [linear(h, f"{p}.output.dense"), a]), f"{p}.output.LayerNorm")
    nodes.append(helper.make_node("Identity", [x], ["last_hidden_state"], name="output"))
    ints = lambda name: helper.make_tensor_value_info(name, TensorProto.INT64, ["batch", "tokens"])
    graph = helper.make_graph(
        nodes,
        "all-mpnet-base-v2",
        [ints("input_ids"), ints("attention_mask"), ints("token_type_ids")],
        [helper.make_tensor_value_info("last_hidden_state", TensorProto.FLOAT, ["batch", "tokens", HIDDEN])],
        inits,
    )
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)], producer_name="socrates mpnet-to-onnx")
    model.ir_version = 8
    onnx.checker.check_model(model)
    onnx.save(model, out)


def numpy_forward(g, ids, mask):
    """The same network in NumPy (reference for --check)."""
    def ln(x, prefix):
        m = x.mean(-1, keepdims=True)
        var = ((x - m) ** 2).mean(-1, keepdims=True)
        return (x - m) / np.sqrt(var + 1e-5) * g(prefix + ".weight") + g(prefix + ".bias")

    erf = np.vectorize(math.erf)
    b, t = ids.shape
    pos = np.cumsum(mask, 1) * mask + PAD
    x = ln(g("embeddings.word_embeddings.weight")[ids] + g("embeddings.position_embeddings.weight")[pos], "embeddings.LayerNorm")
    bias = position_bias(g)[:, :, :t, :t] + (1 - mask[:, None, None, :]) * -1e9
    i = 0
    while True:
        p = f"encoder.layer.{i}"
        try:
            g(f"{p}.attention.attn.q.weight")
        except KeyError:
            break
        lin = lambda y, n: y @ g(f"{p}.{n}.weight").T + g(f"{p}.{n}.bias")
        sh = lambda y: y.reshape(b, t, HEADS, HEAD_DIM).transpose(0, 2, 1, 3)
        q, k, v = sh(lin(x, "attention.attn.q")), sh(lin(x, "attention.attn.k")), sh(lin(x, "attention.attn.v"))
        s = q @ k.transpose(0, 1, 3, 2) / math.sqrt(HEAD_DIM) + bias
        s = np.exp(s - s.max(-1, keepdims=True))
        s /= s.sum(-1, keepdims=True)
        c = (s @ v).transpose(0, 2, 1, 3).reshape(b, t, HIDDEN)
        a = ln(lin(c, "attention.attn.o") + x, f"{p}.attention.LayerNorm")
        h = lin(a, "intermediate.dense")
        h = 0.5 * h * (1 + erf(h / math.sqrt(2)))
        x = ln(lin(h, "output.dense") + a, f"{p}.output.LayerNorm")
        i += 1
    return x


def check(model_dir, out):
    import onnxruntime
    from tokenizers import Tokenizer

    tok = Tokenizer.from_file(f"{model_dir}/tokenizer.json")
    tok.no_padding()
    texts = ["a nurse at the nurses' station", "a person in the pharmacy", "someone who repairs machines"]
    enc = [tok.encode(t).ids for t in texts]
    t = max(map(len, enc))
    ids = np.array([e + [0] * (t - len(e)) for e in enc], np.int64)
    mask = np.array([[1] * len(e) + [0] * (t - len(e)) for e in enc], np.int64)
    session = onnxruntime.InferenceSession(out)
    got = session.run(["last_hidden_state"], {"input_ids": ids, "attention_mask": mask, "token_type_ids": np.zeros_like(ids)})[0]
    want = numpy_forward(weights(model_dir), ids, mask)
    real = mask.astype(bool)
    err = np.abs(got[real] - want[real]).max()
    print(f"onnx vs numpy: max abs difference {err:.2e} over {real.sum()} tokens")
    if not err < 1e-3:
        sys.exit("the ONNX graph does not match the reference")


if __name__ == "__main__":
    if len(sys.argv) < 3:
        sys.exit(__doc__)
    build(sys.argv[1], sys.argv[2])
    if "--check" in sys.argv[3:]:
        check(sys.argv[1], sys.argv[2])
