"""A tiny random-weight llama GGUF model, written in milliseconds, for a real local server.

`write_tiny_gguf` writes a 2-layer, 32-wide ``llama`` model with a byte-level GPT-2 BPE
vocabulary (the 256 byte tokens, one merge and two control tokens) and a Jinja chat
template, so ``llama_cpp.server`` can load it, tokenize any prompt and, under a grammar,
spell any JSON text. Nothing is downloaded; the weights are drawn from ``numpy`` with the
given seed, so the same seed gives the same file byte for byte.

The weights are random except for one "structure" direction (``json_bias=True``, the
default): hidden dimension 0 of every token embedding is a constant that no layer writes
to, so after the RMS norm it is positive whatever the context, and column 0 of the output
matrix then acts as a per-token bias (`_output_bias`). The end-of-sequence token is the
model's first choice whenever the grammar allows it, a closing ``"``, ``}`` or ``]`` the
next, and whitespace, control bytes, non-ASCII bytes, ``-`` and digits the last. So a
grammar-constrained reply is about the shortest JSON the grammar accepts (one-digit
integers, empty free strings, no padding) and ends as soon as it is complete. Without it
(``json_bias=False``) the grammar still holds, but the random model walks through 16-digit
integers and optional spaces, never closes a free string before ``max_tokens``, and puts raw
control characters into strings. Which enum value, which boolean and which digit comes out
is still up to the random part of the weights: the seed, the prompt and, when sampling,
the sampler's seed.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

# Dimensions: small enough that a reply takes milliseconds, large enough for llama.cpp's
# shape checks (head dim == rope dims, GQA with n_head % n_head_kv == 0).
N_LAYER = 2
N_EMBD = 32
N_HEAD = 4
N_HEAD_KV = 2
N_FF = 64
N_CTX_TRAIN = 2048
HEAD_DIM = N_EMBD // N_HEAD

BOS = "<|bos|>"
EOS = "<|eos|>"

# A deliberately simple template: plain-text role tags (tokenized as bytes) and the control
# tokens for BOS/EOS. llama-cpp-python renders it with Jinja2 and uses EOS as the stop token.
CHAT_TEMPLATE = (
    "{{ bos_token }}"
    "{% for message in messages %}"
    "<|{{ message['role'] }}|>\n{{ message['content'] }}{{ eos_token }}\n"
    "{% endfor %}"
    "{% if add_generation_prompt %}<|assistant|>\n{% endif %}"
)


def _bytes_to_unicode() -> dict[int, str]:
    """GPT-2's reversible byte -> printable character map (what llama.cpp's BPE expects)."""
    printable = (
        list(range(ord("!"), ord("~") + 1))
        + list(range(ord("¡"), ord("¬") + 1))
        + list(range(ord("®"), ord("ÿ") + 1))
    )
    chars = printable[:]
    n = 0
    for b in range(256):
        if b not in printable:
            printable.append(b)
            chars.append(256 + n)
            n += 1
    return dict(zip(printable, (chr(c) for c in chars), strict=True))


def _vocab() -> tuple[list[str], list[int], list[str]]:
    """Token texts, token types and merges: 256 byte tokens, "ĠĠ", BOS, EOS."""
    from gguf import TokenType

    b2u = _bytes_to_unicode()
    space = b2u[ord(" ")]
    tokens = [b2u[b] for b in range(256)] + [space + space, BOS, EOS]
    types = [int(TokenType.NORMAL)] * 257 + [int(TokenType.CONTROL)] * 2
    # llama.cpp insists on a merges array for a gpt2 vocab, and gguf drops an empty one.
    merges = [f"{space} {space}"]
    return tokens, types, merges


def _output_bias(tokens: list[str]) -> np.ndarray:
    """Per-token weight on the constant hidden dimension (see the module docstring).

    Logit units: the normed constant dimension is ~2 and the random part of a logit has a
    std of ~1.5 (a maximum of ~5 over the vocabulary), so a weight of 3 is a push of ~6.
    """
    bias = np.zeros(len(tokens), dtype=np.float32)
    bias[tokens.index(EOS)] = 30.0  # stop as soon as the grammar allows it
    bias[tokens.index(BOS)] = -30.0
    bias[0x80:0x100] = -4.0  # keep strings ASCII (UTF-8 lead/continuation bytes)
    # Control bytes: llama-cpp-python's schema grammar lets raw U+0000-U+001F into strings
    # (its `char` rule is [^"\\]), which strict JSON parsers reject; whitespace between
    # tokens is legal but only lengthens the reply.
    bias[0x00:0x20] = -12.0
    bias[0x7F] = -12.0
    bias[ord(" ")] = -12.0
    bias[256] = -12.0  # the double-space token
    bias[ord("-")] = -12.0  # no negative numbers
    bias[[ord(c) for c in "0123456789"]] = -6.0  # one digit, then "," or "}"
    # Closing a string beats everything but EOS (a `}` is also a legal string character), and
    # closing a container beats starting another item; "," gets no push.
    bias[ord('"')] = 10.0
    bias[ord("}")] = 7.0
    bias[ord("]")] = 7.0
    return bias


def write_tiny_gguf(path: Path, seed: int = 0, *, json_bias: bool = True) -> Path:
    """Write the tiny model to `path` (a ``.gguf`` file) and return `path`.

    Deterministic given `seed` (same seed, same bytes). ``json_bias=False`` gives a purely
    random model, to see how a grammar copes with a model with no taste for short JSON.
    """
    import gguf

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(seed)
    tokens, types, merges = _vocab()
    n_vocab = len(tokens)

    def normal(*shape: int, std: float) -> np.ndarray:
        return (rng.standard_normal(shape) * std).astype(np.float32)

    # numpy shapes are ggml's reversed: ggml {n_embd, n_vocab} is numpy (n_vocab, n_embd).
    tok_embd = normal(n_vocab, N_EMBD, std=0.1)
    output = normal(n_vocab, N_EMBD, std=1.0)
    if json_bias:
        # After the RMS norm the constant dimension is ~2 and the others ~1 each; with the
        # rest of the output weights at std 0.3 the random part of a logit has std ~1.5.
        tok_embd[:, 0] = 2.0
        output *= 0.3
        output[:, 0] = _output_bias(tokens)

    tensors: list[tuple[str, np.ndarray]] = [
        ("token_embd.weight", tok_embd),
        ("output_norm.weight", np.ones(N_EMBD, dtype=np.float32)),
        ("output.weight", output),
    ]
    kv_dim = HEAD_DIM * N_HEAD_KV
    for i in range(N_LAYER):
        p = f"blk.{i}."
        tensors += [
            (p + "attn_norm.weight", np.ones(N_EMBD, dtype=np.float32)),
            (p + "attn_q.weight", normal(N_EMBD, N_EMBD, std=0.3)),
            (p + "attn_k.weight", normal(kv_dim, N_EMBD, std=0.3)),
            (p + "attn_v.weight", normal(kv_dim, N_EMBD, std=0.3)),
            (p + "attn_output.weight", normal(N_EMBD, N_EMBD, std=0.1)),
            (p + "ffn_norm.weight", np.ones(N_EMBD, dtype=np.float32)),
            (p + "ffn_gate.weight", normal(N_FF, N_EMBD, std=0.3)),
            (p + "ffn_up.weight", normal(N_FF, N_EMBD, std=0.3)),
            (p + "ffn_down.weight", normal(N_EMBD, N_FF, std=0.02)),
        ]
    if json_bias:
        # Keep the constant dimension constant: no layer writes into it.
        for name, t in tensors:
            if name.endswith(("attn_output.weight", "ffn_down.weight")):
                t[0, :] = 0.0

    w = gguf.GGUFWriter(str(path), arch="llama")
    w.add_name(f"maconav-tiny-llama-seed{seed}")
    w.add_file_type(int(gguf.LlamaFileType.ALL_F32))
    w.add_vocab_size(n_vocab)
    w.add_context_length(N_CTX_TRAIN)
    w.add_embedding_length(N_EMBD)
    w.add_block_count(N_LAYER)
    w.add_feed_forward_length(N_FF)
    w.add_head_count(N_HEAD)
    w.add_head_count_kv(N_HEAD_KV)
    w.add_rope_dimension_count(HEAD_DIM)
    w.add_rope_freq_base(10000.0)
    w.add_layer_norm_rms_eps(1e-5)

    w.add_tokenizer_model("gpt2")
    w.add_tokenizer_pre("gpt-2")
    w.add_token_list(tokens)
    w.add_token_types(types)
    w.add_token_merges(merges)
    w.add_bos_token_id(tokens.index(BOS))
    w.add_eos_token_id(tokens.index(EOS))
    w.add_add_bos_token(True)
    w.add_add_eos_token(False)
    w.add_chat_template(CHAT_TEMPLATE)

    for name, t in tensors:
        w.add_tensor(name, t)
    w.write_header_to_file()
    w.write_kv_data_to_file()
    w.write_tensors_to_file()
    w.close()
    return path
